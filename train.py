"""Train the steering network: `python train.py [overrides]`, `python train.py -m dropout=spatial,element`."""

import sys

import hydra
from omegaconf import DictConfig

from bayesdrive.config import ConfigError
from bayesdrive.training import metric_value, train


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    try:
        record = train(cfg)
    except ConfigError as err:
        sys.exit(f"error: {err}")
    return metric_value(record, cfg.optimized_metric)


if __name__ == "__main__":
    main()
