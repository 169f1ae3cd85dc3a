# Text-HOI evaluator (hoigpt train evaluator). Every key is checked: an unknown key is an error.
name: default
description: frozen all-MiniLM-L6-v2 sentence vectors + trained projection; conv + BiGRU motion encoder
model:
  text_encoder: minilm   # minilm (frozen pretrained sentence vectors) | scratch (word GRU)
  width: 128             # channels of the two strided temporal convolutions (4x down)
  hidden: 128            # GRU hidden size per direction
  embed_dim: 512         # embedding width (unit sphere)
  word_dim: 128          # scratch text encoder: word embedding width
  max_words: 48          # scratch text encoder: words read per caption
  dropout: 0.1
  frame_stride: 2        # read every 2nd frame (15 fps)
train:
  steps: 600
  batch_size: 64
  lr: 0.001              # AdamW, linear warm-up then cosine decay to 5%
  weight_decay: 0.0001
  warmup_steps: 100
  temperature: 0.07      # InfoNCE temperature (cosine similarities)
  val_every: 200
  ckpt_every: 100
  log_every: 50
  seed: 0
  threads: 0             # torch threads (0: torch's default)
