# The embedded language model (hoigpt train lm). Every key is checked: an unknown key is an
# error. `stages` run in order; each may override batch_size and lr.
name: default
description: T5 (d 192, 3+3 layers) over SentencePiece text + HOI tokens, prompt read by frozen MiniLM
model:
  d_model: 192
  d_ff: 512
  d_kv: 48
  num_heads: 4
  num_layers: 3              # encoder blocks
  num_decoder_layers: 3
  dropout: 0.1
  feed_forward_proj: gated-gelu
  relative_attention_num_buckets: 32
  relative_attention_max_distance: 128
  prompt_reader: minilm      # minilm: frozen all-MiniLM-L6-v2 token states, projected | none
  pretrained: ''             # a local Flan-T5 directory (Hugging Face layout) to start from
  text_vocab_size: 1000      # SentencePiece pieces (an upper bound; the corpus may give fewer)
  max_prompt_tokens: 64      # prompt text read per request
  max_steps: 96              # HOI triplets per generated window (4 frames each: 12.8 s)
train:
  batch_size: 32
  lr: 0.001                  # AdamW; each stage warms up, then cosine decay to 10%
  weight_decay: 0.01
  warmup_steps: 50
  grad_clip: 1.0
  ckpt_every: 25
  log_every: 10
  val_every: 100
  val_examples: 48
  seed: 0
  threads: 0
stages:
  # motion-language pre-training: span corruption over HOI spans (with and without their
  # caption) and caption text, plus paired text<->HOI, on short spans
  - name: pretrain
    steps: 120
    max_steps: 16
    tasks: {span: 0.5, t2hoi: 0.3, hoi2t: 0.2}
  # instruction tuning, short spans (single actions and short chains)
  - name: instruct_short
    steps: 380
    max_steps: 32
    batch_size: 24
    tasks: {t2hoi: 0.45, hoi2t: 0.2, predict: 0.12, interpolate: 0.12, hands: 0.11}
  # instruction tuning, whole sequences up to 12.8 s (short-to-long curriculum)
  - name: instruct_long
    steps: 350
    max_steps: 96
    batch_size: 8
    lr: 0.0005
    tasks: {t2hoi: 0.45, hoi2t: 0.2, predict: 0.12, interpolate: 0.12, hands: 0.11}
  # more instruction tuning (the same tasks, captioning weighted up), short then long spans
  - name: instruct_more_short
    steps: 500
    max_steps: 32
    batch_size: 24
    lr: 0.0007
    tasks: {t2hoi: 0.35, hoi2t: 0.3, predict: 0.12, interpolate: 0.12, hands: 0.11}
  - name: instruct_more_long
    steps: 500
    max_steps: 96
    batch_size: 8
    lr: 0.0004
    tasks: {t2hoi: 0.35, hoi2t: 0.3, predict: 0.12, interpolate: 0.12, hands: 0.11}
  # continued instruction tuning (the shipped model: from its step 1675 by --init-from,
  # config/lm/continue_t2hoi.yaml then continue_cfg.yaml), text to HOI weighted up
  - name: final_short
    steps: 250
    max_steps: 32
    batch_size: 24
    lr: 0.0005
    tasks: {t2hoi: 0.5, hoi2t: 0.1, predict: 0.14, interpolate: 0.14, hands: 0.12}
  - name: final_long
    steps: 550
    max_steps: 96
    batch_size: 8
    lr: 0.0003
    tasks: {t2hoi: 0.5, hoi2t: 0.1, predict: 0.14, interpolate: 0.14, hands: 0.12}
  # 10% of the text-to-HOI captions left out: the model learns the prompt without its
  # caption, which classifier-free guidance (decoding below) contrasts with the prompt
  - name: cfg_short
    steps: 500
    max_steps: 32
    batch_size: 24
    lr: 0.0004
    prompt_dropout: 0.1
    tasks: {t2hoi: 0.5, hoi2t: 0.1, predict: 0.14, interpolate: 0.14, hands: 0.12}
  - name: cfg_long
    steps: 50
    max_steps: 96
    batch_size: 12
    lr: 0.0003
    prompt_dropout: 0.1
    tasks: {t2hoi: 0.5, hoi2t: 0.1, predict: 0.14, interpolate: 0.14, hands: 0.12}
# copied into the trained model's config.yaml: the runtime's decoding defaults
decoding:
  guidance_scale: 5.0
