"""Hydra Sweeper plugin for Optuna >= 4: `override hydra/sweeper: optuna` (see docs/SEARCH.md)."""
