# @package _global_
# Multi-objective search: accuracy (val RMSE) against calibration (val calibration error); the Pareto front
# goes to <sweep dir>/optimization_results.yaml. `python train.py -m hparams_search=steering_pareto`.
defaults:
  - override /model/optimizer: sgd   # the search space includes SGD's momentum
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: nsgaii
  - override /hydra/sweeper/pruner: none   # Optuna prunes single-objective studies only

optimized_metric: [val/rmse, val/calibration_error]

hydra:
  mode: MULTIRUN
  sweeper:
    storage: sqlite:///outputs/optuna/steering.db
    study_name: steering_pareto
    n_trials: 40
    directions: [minimize, minimize]
    max_failure_rate: 0.5
    sampler:
      population_size: 10
    params:
      model.optimizer.lr: tag(log, interval(1e-4, 1e-1))
      model.optimizer.momentum: interval(0.5, 0.99)
      dropout.keep_prob.conv: interval(0.5, 1.0)
      dropout.keep_prob.fc: interval(0.2, 1.0)
      dropout: choice(spatial, element, gaussian, gaussian_spatial)
