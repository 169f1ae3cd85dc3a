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
meta:
  step: 850
  total_steps: 850
  status: complete
  stage: instruct_long
  stage_step: 350
  token_corpus:
    corpus:
      name: hoigpt-procedural
      version: '1.1'
    seed: 1
    tokenizer: tokenizer
    train_sequences: 5173
  val_hands_loss: 5.939541816711426
  val_hands_acc: 0.16922339797019958
  val_hoi2t_loss: 0.8970525860786438
  val_hoi2t_acc: 0.7895981073379517
  val_interpolate_loss: 5.76831579208374
  val_interpolate_acc: 0.22042499482631683
  val_predict_loss: 5.917013168334961
  val_predict_acc: 0.18818514049053192
  val_t2hoi_loss: 6.0172271728515625
  val_t2hoi_acc: 0.17372363805770874
