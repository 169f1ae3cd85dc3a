# Continued instruction tuning of the shipped language model, text to HOI weighted up,
# no captioning aids (the captions are read by the clause reader):
#   hoigpt train lm --config config/lm/continue_t2hoi.yaml --data corpus_big \
#     --init-from models/default/language_model --out runs/lm/continue_t2hoi
# The model section comes from --init-from; the schedule is this file's.
base: default.yaml
name: continue_t2hoi
description: continued instruction tuning, text to HOI share 0.5, whole-sequence spans
train:
  val_every: 100
  ckpt_every: 25
stages:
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
# trained without prompt_dropout: no guidance (default.yaml sets it for its last stages)
decoding:
  guidance_scale: 1.0
