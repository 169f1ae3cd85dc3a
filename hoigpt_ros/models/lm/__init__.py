"""The HOI language model: one T5 over text and HOI tokens (HOIGPT sections 3.2 and 3.5).

* :mod:`.vocab` — the text vocabulary (a SentencePiece model trained on the corpus, or a
  local Flan-T5's own tokenizer) plus the HOI tokens in the layout
  ``<HOI> H1L H1R O1 ... HTL HTR OT </HOI>``;
* :mod:`.prompts` — the instruction templates of each task (training and held-out sets);
* :mod:`.grammar` — what may follow a prefix, so that every generated span decodes;
* :mod:`.model` — the T5 and the optional frozen MiniLM prompt reader;
* :mod:`.data`, :mod:`.train` — the token corpus, task examples and training stages;
* :mod:`.decode`, :mod:`.export` — sampling (torch ``generate`` or onnxruntime with a KV
  cache) and the ONNX graphs;
* :mod:`.runtime` — generate / caption / complete over a model directory.
"""
