# @package _global_
# Keep probabilities: conv x FC grid for spatial and element dropout, 3 seeds per cell (90 jobs).
#   python train.py -m +sweep=keep_prob_grid hydra/launcher=joblib
# The report draws one heat map per dropout kind over the grid.
defaults:
  - override /experiment: paper

hydra:
  mode: MULTIRUN
  sweeper:
    params:   # seed first: it varies slowest, so a partial sweep has every setting
      seed: range(3)
      dropout: spatial,element
      dropout.keep_prob.conv: 0.5,0.7,0.8,0.9,0.95
      dropout.keep_prob.fc: 0.5,0.7,0.9
