# The second continuation of the shipped lineage (after continue_t2hoi.yaml), mostly whole
# sequences, with 10% of the text-to-HOI captions left out so that decoding can use
# classifier-free guidance:
#   hoigpt train lm --config config/lm/continue_cfg.yaml --data corpus_big \
#     --init-from runs/lm/continue_t2hoi --out runs/lm/continue_cfg
# (The shipped run's cfg_long ran its first 700 steps under a 2300-step schedule and was
# resumed with this one.)
base: default.yaml
name: continue_cfg
description: continued instruction tuning, text to HOI share 0.5, 10% unconditional
train:
  val_every: 200
  ckpt_every: 50
  prompt_dropout: 0.1
stages:
  - name: cfg_short
    steps: 500
    max_steps: 32
    batch_size: 24
    lr: 0.0004
    tasks: {t2hoi: 0.5, hoi2t: 0.1, predict: 0.14, interpolate: 0.14, hands: 0.12}
  - name: cfg_long
    steps: 50
    max_steps: 96
    batch_size: 12
    lr: 0.0003
    tasks: {t2hoi: 0.5, hoi2t: 0.1, predict: 0.14, interpolate: 0.14, hands: 0.12}
decoding:
  guidance_scale: 5.0
