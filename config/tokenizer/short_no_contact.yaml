# Short-schedule twin of ablation_no_contact.yaml (see short.yaml).
base: short.yaml
name: short_no_contact
description: w/o contact losses (short schedule)
loss:
  contact_approach: 0.0
  contact_region: 0.0
