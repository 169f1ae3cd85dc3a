# Continued instruction tuning of the shipped language model, with the captioning aids
# (models/lm/content.py) and text to HOI kept at the instruction stages' 0.45 share:
#   hoigpt train lm --config config/lm/continue.yaml --data corpus_big \
#     --init-from models/default/language_model --out runs/lm/continue
# The model section comes from --init-from; the schedule and the aids are this file's.
base: default.yaml
name: continue
description: continued instruction tuning, captioning aids on, text to HOI share 0.45
train:
  decoder_word_dropout: 0.25
  content_loss_weight: 0.5
  val_every: 100
  ckpt_every: 25
stages:
  - name: continue_short
    steps: 800
    max_steps: 32
    batch_size: 24
    lr: 0.0005
    tasks: {t2hoi: 0.45, hoi2t: 0.25, predict: 0.1, interpolate: 0.1, hands: 0.1}
  - name: continue_long
    steps: 600
    max_steps: 96
    batch_size: 8
    lr: 0.0003
    tasks: {t2hoi: 0.45, hoi2t: 0.25, predict: 0.1, interpolate: 0.1, hands: 0.1}
# trained without prompt_dropout: no guidance (default.yaml sets it for its last stages)
decoding:
  guidance_scale: 1.0
