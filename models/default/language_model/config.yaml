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
  name: continue_cfg
  description: continued instruction tuning, text to HOI share 0.5, 10% unconditional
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
    ckpt_every: 50
    log_every: 10
    val_every: 200
    val_examples: 48
    seed: 0
    threads: 0
    prompt_dropout: 0.1
  stages:
  - name: cfg_short
    steps: 500
    max_steps: 32
    batch_size: 24
    lr: 0.0004
    tasks:
      t2hoi: 0.5
      hoi2t: 0.1
      predict: 0.14
      interpolate: 0.14
      hands: 0.12
  - name: cfg_long
    steps: 2300
    max_steps: 96
    batch_size: 12
    lr: 0.0003
    tasks:
      t2hoi: 0.5
      hoi2t: 0.1
      predict: 0.14
      interpolate: 0.14
      hands: 0.12
meta:
  step: 550
  total_steps: 2800
  status: running
  init_from: run
  stage: cfg_long
  stage_step: 50
  token_corpus:
    corpus:
      name: hoigpt-procedural
      version: '1.1'
    seed: 1
    tokenizer: tokenizer
    train_sequences: 5173
  val_hands_loss: 3.2226967811584473
  val_hands_acc: 0.5549196004867554
  val_hoi2t_loss: 0.5105398893356323
  val_hoi2t_acc: 0.8404908180236816
  val_interpolate_loss: 3.188157796859741
  val_interpolate_acc: 0.5957918167114258
  val_predict_loss: 3.195908784866333
  val_predict_acc: 0.5905905961990356
  val_t2hoi_loss: 3.3462939262390137
  val_t2hoi_acc: 0.5589958429336548
decoding:
  guidance_scale: 5.0
