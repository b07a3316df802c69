# @package _global_
# Optuna search over the optimiser and the keep probabilities: `python train.py -m hparams_search=steering`.
# Re-running the same command resumes the study; start it in several shells to add workers (docs/SEARCH.md).
defaults:
  - override /model/optimizer: sgd   # the search space includes SGD's momentum
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe
  - override /hydra/sweeper/pruner: median

optimized_metric: val/rmse

hydra:
  mode: MULTIRUN
  sweeper:
    storage: sqlite:///outputs/optuna/steering.db
    study_name: steering
    n_trials: 30   # the study's total, counted over every run and worker
    direction: minimize
    max_failure_rate: 0.5   # a diverging lr is a result, not a reason to stop
    params:
      model.optimizer.lr: tag(log, interval(1e-4, 1e-1))
      model.optimizer.momentum: interval(0.5, 0.99)
      dropout.keep_prob.conv: interval(0.5, 1.0)
      dropout.keep_prob.fc: interval(0.2, 1.0)
