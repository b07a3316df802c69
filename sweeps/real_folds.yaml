# @package _global_
# Blocked cross-validation over time on recorded logs (docs/DATA.md): each of 5 contiguous blocks of every
# drive is the test split once, the next block validation, 3 seeds per fold (15 jobs). The real-log
# targets are read over all of them (docs/EXPERIMENTS.md, "Real roads"), not over one split of a short log.
# Needs a log source; the built-in world has no time blocks:
#   python train.py -m +sweep=real_folds data=udacity_ch2 data.root=../shared/data/udacity-ch2-first-half \
#     hydra/launcher=joblib hydra.sweep.dir=outputs/sweeps/ch2-folds
hydra:
  mode: MULTIRUN
  sweeper:
    params:   # seed first: it varies slowest, so a partial sweep has every fold
      seed: range(3)
      data.source.split.folds: "5"
      data.source.split.fold: range(5)
