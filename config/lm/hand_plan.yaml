# Instruction tuning of the shipped language model with a hand plan: every text-to-HOI
# target starts with a token naming the acting hands (left, right or both; see
# models/lm/vocab.py), so the model decides from the prompt which hands act before the
# motion it then conditions on. The three ids are added to the shipped vocabulary.
#   hoigpt train lm --config config/lm/hand_plan.yaml --data corpus_big \
#     --init-from models/default/language_model --out runs/lm/hand_plan
# The model section comes from --init-from; the schedule is this file's.
base: default.yaml
name: hand_plan
description: instruction tuning with a hand-plan token before each text-to-HOI span
train:
  hand_plan: true
  val_every: 100
  ckpt_every: 25
stages:
  - name: plan_short
    steps: 700
    max_steps: 32
    batch_size: 24
    lr: 0.0005
    tasks: {t2hoi: 0.55, hoi2t: 0.15, predict: 0.1, interpolate: 0.1, hands: 0.1}
  - name: plan_long
    steps: 250
    max_steps: 96
    batch_size: 8
    lr: 0.0003
    tasks: {t2hoi: 0.55, hoi2t: 0.15, predict: 0.1, interpolate: 0.1, hands: 0.1}
# trained without prompt_dropout: no guidance (default.yaml sets it for its last stages)
decoding:
  guidance_scale: 1.0
