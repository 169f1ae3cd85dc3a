# Seconds-long evaluator run for tests.
name: tiny
description: test-sized evaluator
model: {text_encoder: scratch, width: 16, hidden: 16, embed_dim: 32, word_dim: 8}
train: {steps: 6, batch_size: 8, val_every: 0, ckpt_every: 3, log_every: 2, warmup_steps: 1}
