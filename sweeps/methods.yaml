# @package _global_
# The uncertainty methods side by side (docs/METHODS.md): every method x 5 seeds on the paper's network
# and settings (experiment=paper: spatial dropout keep 0.9 conv / 0.5 FC, T = 50; the recipe's optimiser
# and epochs). The ensemble trains its 5 members in each job. On the built-in world with its conditions,
# night and fog held out of training and validation: the test split holds them, so metrics.json's `ood`
# says how well each method's variance tells the unseen conditions from the seen ones.
#   python train.py -m +sweep=methods hydra/launcher=joblib hydra.sweep.dir=outputs/sweeps/methods  # 25 jobs
#   python train.py -m +sweep=methods data=udacity_ch2 data.root=../shared/data/udacity-ch2-first-half \
#     data.holdout=null hydra.sweep.dir=outputs/sweeps/methods-ch2                   # the real drive
# Then: python -m bayesdrive.analysis compare outputs/sweeps/methods
# and the seeds of each method as a 5-member ensemble of its own:
#   python -m bayesdrive.analysis ensemble outputs/sweeps/methods --by method
defaults:
  - override /experiment: paper
  - override /data: synthetic_conditions

data:
  holdout: {time: [night], weather: [fog]}

hydra:
  mode: MULTIRUN
  sweeper:
    params:   # seed first: it varies slowest, so a partial sweep has every setting
      seed: range(5)
      method: mc_dropout,gaussian_head,evidential,mixture,ensemble
