# Fine-tuning of a trained language model that makes the captioner read its HOI input:
#   hoigpt train lm --config config/lm/captions.yaml --data corpus_big \
#     --init-from models/default/language_model --out runs/lm/captions
# The model section comes from --init-from; the schedule and the captioning aids are
# this file's (models/lm/content.py: decoder word dropout, verbs / object / hands
# classification from the encoder's states of hoi2t examples).
base: default.yaml
name: captions
description: fine-tuning with decoder word dropout and the content classification
train:
  decoder_word_dropout: 0.25
  content_loss_weight: 0.5
  val_every: 100
  ckpt_every: 25
stages:
  - name: captions_short
    steps: 800
    max_steps: 32
    batch_size: 24
    lr: 0.0005
    tasks: {t2hoi: 0.3, hoi2t: 0.4, predict: 0.1, interpolate: 0.1, hands: 0.1}
  - name: captions_long
    steps: 400
    max_steps: 96
    batch_size: 8
    lr: 0.0003
    tasks: {t2hoi: 0.3, hoi2t: 0.4, predict: 0.1, interpolate: 0.1, hands: 0.1}
# trained without prompt_dropout: no guidance (default.yaml sets it for its last stages)
decoding:
  guidance_scale: 1.0
