"""Training throughput: the Lightning module against a bare PyTorch loop, and the loader on its own.

    python benchmarks/bench_train.py                              # the default config, a 400-frame world
    python benchmarks/bench_train.py data.num_workers=2 data.batch_size=64

Arguments are Hydra overrides of conf/train.yaml. Both loops train the same network (same init), on the
same loader and optimizer, for `--epochs` epochs; the first epoch of each is a warm-up and the median of
the others is reported. Prints a table; asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import hydra
import lightning.pytorch as pl
import torch
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, open_dict

import bayesdrive.config  # noqa: F401  (registers the schema)

CONF = Path(__file__).resolve().parents[1] / "conf"
# A 400-frame world; a smaller step size than the default keeps the short runs finite (a diverged run's
# NaN arithmetic is several times slower on CPU and would skew the comparison). Overridable.
DEFAULTS = [
    "data.source.train_drives=4",
    "data.source.val_drives=1",
    "data.source.test_drives=1",
    "model.optimizer.lr=0.005",
]


class EpochTimer(pl.Callback):
    def __init__(self) -> None:
        self.seconds: list[float] = []

    def on_train_epoch_start(self, trainer: pl.Trainer, module: pl.LightningModule) -> None:
        self.start = time.perf_counter()

    def on_train_epoch_end(self, trainer: pl.Trainer, module: pl.LightningModule) -> None:
        self.seconds.append(time.perf_counter() - self.start)


def config(overrides: list[str], output_dir: str) -> DictConfig:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[*DEFAULTS, "logger=none", "callbacks=none", *overrides])
    with open_dict(cfg):
        cfg.paths.output_dir = output_dir
    return cfg


def build(cfg: DictConfig) -> tuple[pl.LightningDataModule, pl.LightningModule]:
    pl.seed_everything(cfg.seed, workers=True)
    datamodule = hydra.utils.instantiate(cfg.data)
    module = hydra.utils.instantiate(cfg.model)
    module.set_label_statistics(*datamodule.train_label_stats())
    return datamodule, module


def lightning_epochs(cfg: DictConfig, epochs: int) -> list[float]:
    datamodule, module = build(cfg)
    timer = EpochTimer()
    trainer = hydra.utils.instantiate(
        cfg.trainer,
        max_epochs=epochs,
        logger=False,
        callbacks=[timer],
        enable_checkpointing=False,
        limit_val_batches=0,
        num_sanity_val_steps=0,
        enable_progress_bar=False,
    )
    trainer.fit(module, datamodule=datamodule)
    return timer.seconds


def bare_epochs(cfg: DictConfig, epochs: int) -> list[float]:
    """The same steps without Lightning: zero_grad, forward, MSE on scaled labels, backward, step."""
    datamodule, module = build(cfg)
    net, scale = module.net.train(), module.label_scale
    optimizer = module.configure_optimizers()
    optimizer = optimizer["optimizer"] if isinstance(optimizer, dict) else optimizer
    loader = datamodule.train_dataloader()
    seconds = []
    for epoch in range(epochs):
        loader.sampler.set_epoch(epoch)
        start = time.perf_counter()
        for x, y, _ in loader:
            optimizer.zero_grad(set_to_none=True)
            loss = torch.nn.functional.mse_loss(net(x), y / scale)
            loss.backward()
            optimizer.step()
        seconds.append(time.perf_counter() - start)
    return seconds


def loader_epochs(cfg: DictConfig, epochs: int) -> list[float]:
    datamodule, _ = build(cfg)
    loader = datamodule.train_dataloader()
    seconds = []
    for _ in range(epochs):
        start = time.perf_counter()
        for _batch in loader:
            pass
        seconds.append(time.perf_counter() - start)
    return seconds


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--epochs", type=int, default=4, help="per loop; the first is a warm-up")
    p.add_argument("overrides", nargs="*", help="Hydra overrides of conf/train.yaml")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = config(args.overrides, tmp)
        frames = len(build(cfg)[0].dataset("train"))
        load = os.getloadavg()
        print(f"torch {torch.__version__}; threads {torch.get_num_threads()}; loadavg at start {load}")
        print(
            f"train frames {frames}; batch {cfg.data.batch_size}; num_workers {cfg.data.num_workers}; "
            f"trainer {cfg.trainer.accelerator} precision {cfg.trainer.precision} "
            f"deterministic {cfg.trainer.deterministic}; epochs {args.epochs} (first is warm-up)\n"
        )
        runs = {
            "lightning": lightning_epochs(cfg, args.epochs),
            "bare loop": bare_epochs(cfg, args.epochs),
            "loader only": loader_epochs(cfg, args.epochs),
        }
    rate = {k: frames / statistics.median(v[1:] if len(v) > 1 else v) for k, v in runs.items()}
    print(f"{'loop':12s} {'samples/s':>10s}   epoch seconds")
    for name, seconds in runs.items():
        print(f"{name:12s} {rate[name]:10.1f}   {' '.join(f'{s:.2f}' for s in seconds)}")
    print(f"\nlightning / bare loop: {rate['lightning'] / rate['bare loop']:.3f}   (target >= 0.95)")
    print(f"loader / training step rate: {rate['loader only'] / rate['lightning']:.1f}x   (target >= 3)")
    print(f"loadavg at end {os.getloadavg()}")


if __name__ == "__main__":
    main()
