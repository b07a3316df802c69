"""Optuna hyperparameter search: the loop behind the `optuna` Hydra sweeper and the pruning callback.

Submodules import optuna; import them where needed (`bayesdrive.search.pruning`, `bayesdrive.search.sweep`).
"""
