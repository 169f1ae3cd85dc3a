# Training data when no corpus is given (--data CORPUS_DIR, or a recipe stage's corpus).
data:
  corpus: null
  synthetic: {sequences: 64, frames: 128}
