# @package _global_
# Every dropout kind on the paper's settings, 5 seeds each (25 jobs); `none` is the deterministic baseline.
#   python train.py -m +sweep=dropout_family
defaults:
  - override /experiment: paper

hydra:
  mode: MULTIRUN
  sweeper:
    params:   # seed first: it varies slowest, so a partial sweep has every setting
      seed: range(5)
      dropout: element,spatial,gaussian,gaussian_spatial,none
