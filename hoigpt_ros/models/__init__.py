"""Models (torch): the HOI tokenizer (hand-object-decomposed VQ-VAE) and its tooling.

Tokenizer modules:

* :mod:`.features` — invertible feature transform (hands relative to the object, left
  hand mirrored) and per-dimension normalisation;
* :mod:`.layers`, :mod:`.quantizer`, :mod:`.tokenizer` — Conv1D/ResNet1D encoders and
  decoders, frozen PointNet, EMA codebooks with dead-code reset, the model and its
  ablations; :mod:`.tokens` — config, token layout ``<HOI> L R O ... </HOI>``;
* :mod:`.losses` — L_tok + L_geo; :mod:`.trainer` — YAML-configured, resumable,
  DDP-capable training; :mod:`.evaluate` — the Table 3 style ablation table;
* :mod:`.checkpoint` — safetensors model directories; :mod:`.export` — ONNX;
  :mod:`.runtime` — :class:`~.runtime.TokenizerRuntime` (onnxruntime, torch fallback);
* :mod:`.bench`, :mod:`.synthetic` — speed figures and synthetic test data.
"""
