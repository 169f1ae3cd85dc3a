# The shipped tokenizer's config (models/default/tokenizer/config.yaml without its meta):
# the last stage of the recipe (recipes/default.yaml), which starts from the stage-10
# model. Trained from scratch this config is not the shipped model; the recipe is:
#   hoigpt train tokenizer --recipe default --out runs/recipe
# The layout of this folder is in README.md.
base: stages/stage11_articulation.yaml
