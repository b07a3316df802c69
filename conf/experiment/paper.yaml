# @package _global_
# Amini et al. 2017: spatial dropout, keep probabilities 0.9 (conv) and 0.5 (FC), T = 50, SGD from the first
# step (no dropout curriculum).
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
