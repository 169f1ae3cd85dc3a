format: hoigpt-evaluator
version: 1
model:
  text_encoder: minilm
  width: 128
  hidden: 128
  embed_dim: 512
  word_dim: 128
  max_words: 48
  dropout: 0.1
  frame_stride: 2
meta:
  step: 600
  steps: 600
  status: complete
  data: hoigpt-procedural 1.1 seed 1, 6000 sequences (corpus_big)
  parameters: 1332480
  train_sequences: 5173
  val_top1: 0.9703125
  val_top2: 0.99921875
  val_top3: 1.0
  val_mmdist: 0.42520046581590326
  val_heldout_top1: 0.93984375
  val_heldout_top2: 0.9953125
  val_heldout_top3: 0.99921875
  val_heldout_mmdist: 0.5446646616668694
  config:
    name: default
    description: frozen all-MiniLM-L6-v2 sentence vectors + trained projection; conv
      + BiGRU motion encoder
    model:
      text_encoder: minilm
      width: 128
      hidden: 128
      embed_dim: 512
      word_dim: 128
      max_words: 48
      dropout: 0.1
      frame_stride: 2
    train:
      steps: 600
      batch_size: 64
      lr: 0.001
      weight_decay: 0.0001
      warmup_steps: 100
      temperature: 0.07
      val_every: 200
      ckpt_every: 100
      log_every: 50
      seed: 0
      threads: 0
