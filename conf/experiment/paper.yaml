# @package _global_
# Amini et al. 2017: spatial dropout, keep probabilities 0.9 (conv) and 0.5 (FC), T = 50, SGD.
defaults:
  - override /dropout: spatial

dropout:
  keep_prob:
    conv: 0.9
    fc: 0.5
mc:
  samples: 50
  val_samples: 50
trainer:
  max_epochs: 20
