format: hoigpt-language-model
version: 1
model:
  d_model: 192
  d_ff: 512
  d_kv: 48
  num_heads: 4
  num_layers: 3
  num_decoder_layers: 3
  dropout: 0.1
  feed_forward_proj: gated-gelu
  relative_attention_num_buckets: 32
  relative_attention_max_distance: 128
  prompt_reader: minilm
  pretrained: ''
  text_vocab_size: 1000
  max_prompt_tokens: 64
  max_steps: 96
tokenizer: tokenizer
train:
  name: default
  description: T5 (d 192, 3+3 layers) over SentencePiece text + HOI tokens, prompt
    read by frozen MiniLM
  model:
    d_model: 192
    d_ff: 512
    d_kv: 48
    num_heads: 4
    num_layers: 3
    num_decoder_layers: 3
    dropout: 0.1
    feed_forward_proj: gated-gelu
    relative_attention_num_buckets: 32
    relative_attention_max_distance: 128
    prompt_reader: minilm
    pretrained: ''
    text_vocab_size: 1000
    max_prompt_tokens: 64
    max_steps: 96
  train:
    batch_size: 32
    lr: 0.001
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
  - name: pretrain
    steps: 120
    max_steps: 16
    tasks:
      span: 0.5
      t2hoi: 0.3
      hoi2t: 0.2
  - name: instruct_short
    steps: 380
    max_steps: 32
    batch_size: 24
    tasks:
      t2hoi: 0.45
      hoi2t: 0.2
      predict: 0.12
      interpolate: 0.12
      hands: 0.11
  - name: instruct_long
    steps: 350
    max_steps: 96
    batch_size: 8
    lr: 0.0005
    tasks:
      t2hoi: 0.45
      hoi2t: 0.2
      predict: 0.12
      interpolate: 0.12
      hands: 0.11
  - name: instruct_more_short
    steps: 500
    max_steps: 32
    batch_size: 24
    lr: 0.0007
    tasks: &id001
      t2hoi: 0.35
      hoi2t: 0.3
      predict: 0.12
      interpolate: 0.12
      hands: 0.11
  - name: instruct_more_long
    steps: 500
    max_steps: 96
    batch_size: 8
    lr: 0.0004
    tasks: *id001
meta:
  step: 1675
  total_steps: 1850
  status: running
  stage: instruct_more_long
  stage_step: 325
  token_corpus:
    corpus:
      name: hoigpt-procedural
      version: '1.1'
    seed: 1
    tokenizer: tokenizer
    train_sequences: 5173
  val_hands_loss: 4.5812201499938965
  val_hands_acc: 0.387503981590271
  val_hoi2t_loss: 0.6417046785354614
  val_hoi2t_acc: 0.8045705556869507
  val_interpolate_loss: 4.466261863708496
  val_interpolate_acc: 0.42435774207115173
  val_predict_loss: 4.54420804977417
  val_predict_acc: 0.4009338319301605
  val_t2hoi_loss: 4.6553497314453125
  val_t2hoi_acc: 0.3728872537612915
