"""Training throughput: the Lightning module against a bare PyTorch loop, and the loader on its own.

    python benchmarks/bench_train.py                              # the default config, a 400-frame world
    python benchmarks/bench_train.py data.num_workers=2 data.batch_size=64

Arguments are Hydra overrides of conf/train.yaml. Both loops train the same network (same init, full
dropout rates from the first step), on the same loader and optimizer, interleaved: after each Lightning
epoch a callback runs one bare-loop epoch and one loader-only epoch, so the shared host's speed drift
slows all three alike. The first round is a warm-up; ratios are medians of per-round ratios. Prints a
table; asserts nothing about speed.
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
    "dropout.warmup_epochs=0",  # the bare loop has no curriculum: same noise in both
]


class Interleaved(pl.Callback):
    """Times each Lightning epoch, then runs and times one bare-loop epoch and one loader-only epoch."""

    def __init__(self, cfg: DictConfig) -> None:
        self.seconds: dict[str, list[float]] = {"lightning": [], "bare loop": [], "loader only": []}
        self.bare = BareLoop(cfg)
        self.loader = build(cfg)[0].train_dataloader()

    def on_train_epoch_start(self, trainer: pl.Trainer, module: pl.LightningModule) -> None:
        self.start = time.perf_counter()

    def on_train_epoch_end(self, trainer: pl.Trainer, module: pl.LightningModule) -> None:
        self.seconds["lightning"].append(time.perf_counter() - self.start)
        self.seconds["bare loop"].append(self.bare.epoch(trainer.current_epoch))
        start = time.perf_counter()
        for _batch in self.loader:
            pass
        self.seconds["loader only"].append(time.perf_counter() - start)


class BareLoop:
    """The same steps without Lightning: zero_grad, forward, MSE on scaled labels, backward, step."""

    def __init__(self, cfg: DictConfig) -> None:
        datamodule, module = build(cfg)
        self.net, self.scale = module.net.train(), module.label_scale
        optimizer = module.configure_optimizers()
        self.optimizer = optimizer["optimizer"] if isinstance(optimizer, dict) else optimizer
        self.loader = datamodule.train_dataloader()

    def epoch(self, epoch: int) -> float:
        self.loader.sampler.set_epoch(epoch)
        start = time.perf_counter()
        for x, y, _ in self.loader:
            self.optimizer.zero_grad(set_to_none=True)
            loss = torch.nn.functional.mse_loss(self.net(x), y / self.scale)
            loss.backward()
            self.optimizer.step()
        return time.perf_counter() - start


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


def interleaved_epochs(cfg: DictConfig, epochs: int) -> dict[str, list[float]]:
    datamodule, module = build(cfg)
    timer = Interleaved(cfg)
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


def median_ratio(a: list[float], b: list[float]) -> float:
    """Median over the rounds after the warm-up of a[i] / b[i]."""
    pairs = list(zip(a, b, strict=True))
    return statistics.median(x / y for x, y in (pairs[1:] if len(pairs) > 1 else pairs))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--epochs", type=int, default=6, help="rounds; the first is a warm-up")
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
        runs = interleaved_epochs(cfg, args.epochs)
    rate = {k: frames / statistics.median(v[1:] if len(v) > 1 else v) for k, v in runs.items()}
    print(f"{'loop':12s} {'samples/s':>10s}   epoch seconds")
    for name, seconds in runs.items():
        print(f"{name:12s} {rate[name]:10.1f}   {' '.join(f'{s:.2f}' for s in seconds)}")
    speed = median_ratio(runs["bare loop"], runs["lightning"])
    feed = median_ratio(runs["lightning"], runs["loader only"])
    print(f"\nlightning / bare loop: {speed:.3f}   (target >= 0.95)")
    print(f"loader / training step rate: {feed:.1f}x   (target >= 3)")
    print(f"loadavg at end {os.getloadavg()}")


if __name__ == "__main__":
    main()
