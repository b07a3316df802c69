"""Train the steering network: `python train.py [overrides]`, `python train.py -m dropout=spatial,element`."""

import math
import os
import sys

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from bayesdrive import stopping
from bayesdrive.apps.train import metric_value, train
from bayesdrive.config import exit_on_renamed
from bayesdrive.console import quiet_dependencies
from bayesdrive.distributed import remember_entry
from bayesdrive.errors import InputError

quiet_dependencies()


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    quiet_dependencies()  # again: launcher worker processes (joblib, submitit) receive main, not this module
    stopping.install()  # again: submitit sets its own handlers before it calls main
    if os.environ.get("OMP_NUM_THREADS"):  # hydra/launcher=joblib: loky sets it to cores // n_jobs per job
        torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    try:
        record = train(cfg)
    except Exception as err:
        if not multirun:  # a single run fails loudly; its metrics.json already says why
            if isinstance(err, InputError):
                sys.exit(f"error: {err}")
            raise
        print(f"error: job {HydraConfig.get().job.num} failed: {err}", file=sys.stderr)
        return math.nan  # the record is written; the sweep goes on
    if record["status"] != "completed":
        if not multirun:
            sys.exit(f"error: run {record['status']}: {record.get('error', '')}")
        return math.nan
    return metric_value(record, cfg.optimized_metric)


if __name__ == "__main__":
    remember_entry(__file__)  # DDP child ranks re-run this app (bayesdrive.distributed)
    exit_on_renamed(sys.argv[1:])
    stopping.run_app(main, "train.py")
