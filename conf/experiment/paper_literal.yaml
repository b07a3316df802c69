# @package _global_
# experiment=paper read literally: SGD from the first step, no dropout curriculum, 20 epochs. Measured on the
# built-in world it does not leave the predict-zero level (docs/EXPERIMENTS.md, "Why the default optimiser
# and dropout curriculum differ from the paper"); kept to show that.
defaults:
  - override /dropout: spatial
  - override /model/optimizer: sgd

dropout:
  keep_prob:
    conv: 0.9
    fc: 0.5
  warmup_steps: 0
mc:
  samples: 50
  val_samples: 50
trainer:
  max_epochs: 20
