"""The `hydra/sweeper: optuna` config node, with `hydra/sweeper/sampler` and `hydra/sweeper/pruner` groups.

Kept import-light: Hydra imports every plugin module on every start. No `from __future__ import
annotations`: Hydra loads plugin modules outside sys.modules, where dataclasses cannot resolve them.
"""

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore

# Any Optuna sampler or pruner works by _target_; these are the named shortcuts. Every sampler has a seed,
# combined with each trial's number, so a fixed seed never repeats a configuration across runs.
SAMPLERS: dict[str, dict[str, Any]] = {
    "tpe": {  # constant_liar: parallel workers spread out instead of asking for the same point
        "_target_": "optuna.samplers.TPESampler",
        "seed": 0,
        "n_startup_trials": 10,
        "multivariate": True,
        "constant_liar": True,
    },
    "random": {"_target_": "optuna.samplers.RandomSampler", "seed": 0},
    "gp": {"_target_": "optuna.samplers.GPSampler", "seed": 0, "n_startup_trials": 10},
    "cmaes": {"_target_": "optuna.samplers.CmaEsSampler", "seed": 0, "n_startup_trials": 1},  # needs `cmaes`
    "nsgaii": {"_target_": "optuna.samplers.NSGAIISampler", "seed": 0, "population_size": 50},
    "qmc": {"_target_": "optuna.samplers.QMCSampler", "seed": 0, "qmc_type": "sobol"},
    "grid": {"_target_": "optuna.samplers.GridSampler", "seed": 0},  # search_space: from params
}
PRUNERS: dict[str, dict[str, Any]] = {
    "none": {"_target_": "optuna.pruners.NopPruner"},
    "median": {"_target_": "optuna.pruners.MedianPruner", "n_startup_trials": 5, "n_warmup_steps": 0},
    "percentile": {
        "_target_": "optuna.pruners.PercentilePruner",
        "percentile": 25.0,
        "n_startup_trials": 5,
        "n_warmup_steps": 0,
    },
    "successive_halving": {"_target_": "optuna.pruners.SuccessiveHalvingPruner", "reduction_factor": 4},
    "hyperband": {"_target_": "optuna.pruners.HyperbandPruner", "min_resource": 1, "reduction_factor": 3},
}


@dataclass
class OptunaSweeperConf:
    _target_: str = "hydra_plugins.bayesdrive_optuna_sweeper.sweeper.OptunaSweeper"
    defaults: list[Any] = field(default_factory=lambda: ["_self_", {"sampler": "tpe"}, {"pruner": "none"}])
    # A SQLAlchemy URL; a relative SQLite path is taken from the working directory.
    storage: str = "sqlite:///outputs/optuna/search.db"
    study_name: str = "search"
    # The study's total target across resumed runs and parallel workers.
    n_trials: int = 20
    # Trials per launcher batch (run in parallel by a parallel launcher, e.g. joblib).
    n_jobs: int = 1
    direction: str = "minimize"
    # Multi-objective: replaces `direction`; the task returns one value per entry.
    directions: list[str] | None = None
    sampler: Any = None
    # Jobs report val loss per epoch; the pruner decides from it (single-objective studies only).
    pruner: Any = None
    # Search space in Hydra's sweep syntax, {config key: "interval(...)" | "choice(...)" | ...}.
    params: dict[str, str] | None = None
    # Stop (non-zero exit) once the share of this worker's trials that FAIL exceeds it.
    max_failure_rate: float = 0.0
    # Seconds between heartbeats of running trials; a trial silent for grace_period (default 2x) is stale.
    heartbeat_interval: int = 10
    grace_period: int | None = None
    # Times a stale trial (its worker died) is re-queued with the same params.
    max_retry: int = 1
    # Samplers and pruners arrive as configs: the sweeper instantiates them (a sampler per trial).
    _recursive_: bool = False


cs = ConfigStore.instance()
cs.store(group="hydra/sweeper", name="optuna", node=OptunaSweeperConf, provider="bayesdrive")
for name, node in SAMPLERS.items():
    cs.store(group="hydra/sweeper/sampler", name=name, node=node, provider="bayesdrive")
for name, node in PRUNERS.items():
    cs.store(group="hydra/sweeper/pruner", name=name, node=node, provider="bayesdrive")
