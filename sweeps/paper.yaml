# @package _global_
# The paper's comparison (Amini et al. 2017, Fig. 3): spatial vs element-wise dropout on the paper's
# settings (experiment=paper: keep 0.9 conv / 0.5 FC, T = 50; the recipe's optimiser and epochs), 10 seeds
# each.
#   python train.py -m +sweep=paper                                   # 20 jobs
#   python train.py -m +sweep=paper seed=0,1,2 trainer.max_epochs=5   # smaller: CLI values win
# Then: python -m bayesdrive.analysis compare <sweep dir>
defaults:
  - override /experiment: paper

hydra:
  mode: MULTIRUN
  sweeper:
    params:   # seed first: it varies slowest, so a partial sweep has every setting
      seed: range(10)
      dropout: spatial,element
