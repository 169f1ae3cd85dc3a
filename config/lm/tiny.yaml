# Seconds-long language-model run for tests.
name: tiny
description: test-sized language model
model: {d_model: 32, d_ff: 64, d_kv: 8, num_heads: 2, num_layers: 1, num_decoder_layers: 1,
        prompt_reader: none, text_vocab_size: 200, max_steps: 24}
train: {batch_size: 4, ckpt_every: 2, log_every: 1, val_every: 0, val_examples: 4, warmup_steps: 1}
stages:
  - {name: pretrain, steps: 2, max_steps: 8, tasks: {span: 1, t2hoi: 1}}
  - {name: instruct, steps: 2, max_steps: 24, tasks: {t2hoi: 1, hoi2t: 1, predict: 1, interpolate: 1, hands: 1}}
