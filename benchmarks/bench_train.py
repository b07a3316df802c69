"""Training throughput: the Lightning job at the default precision against today's fp32 path, the bare loop.

    python benchmarks/bench_train.py                              # the default config, a 400-frame world
    python benchmarks/bench_train.py data.num_workers=2 data.batch_size=64

Arguments are Hydra overrides of conf/train.yaml. Three Lightning jobs train the same network (same
init, full dropout rates from the first step) on the same loader: spatial dropout at the default
precision (`trainer.precision=auto`, channels_last), element dropout at the default precision, and
spatial dropout in fp32 NCHW (the former default). After each Lightning epoch a callback runs one
bare-loop epoch of the same settings, one bare-loop epoch of the default spatial job (the reference
that drift-corrects comparisons across jobs) and one loader-only epoch, so the shared host's speed
drift slows them alike. The first round is a warm-up; ratios are medians of per-round ratios. Prints a
table; asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import contextlib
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
from bayesdrive.apps.train import trainer_precision

CONF = Path(__file__).resolve().parents[1] / "conf"
# A 400-frame world; a smaller step size than the default keeps the short runs finite (a diverged run's
# NaN arithmetic is several times slower on CPU and would skew the comparison). Overridable.
DEFAULTS = [
    "data.source.train_drives=4",
    "data.source.val_drives=1",
    "data.source.test_drives=1",
    "model.optimizer.lr=0.0005",
    "dropout.warmup_steps=0",  # the bare loop has no curriculum: same noise in both
]
JOBS = {
    "spatial, default precision": [],
    "element, default precision": ["dropout=element"],
    "spatial, fp32 NCHW": ["trainer.precision=32-true", "model.channels_last=false"],
    "spatial, Adam per-tensor loop": ["model.optimizer.fused=false"],  # torch's default on CPU
}


class Interleaved(pl.Callback):
    """Times each Lightning epoch, then a bare-loop epoch of the job and of the reference, and the loader."""

    def __init__(self, cfg: DictConfig, reference: DictConfig) -> None:
        self.seconds: dict[str, list[float]] = {
            "lightning": [],
            "bare loop": [],
            "reference": [],
            "loader": [],
        }
        self.bare, self.reference = BareLoop(cfg), BareLoop(reference)
        self.loader = build(cfg)[0].train_dataloader()

    def on_train_epoch_start(self, trainer: pl.Trainer, module: pl.LightningModule) -> None:
        self.start = time.perf_counter()

    def on_train_epoch_end(self, trainer: pl.Trainer, module: pl.LightningModule) -> None:
        self.seconds["lightning"].append(time.perf_counter() - self.start)
        self.seconds["bare loop"].append(self.bare.epoch(trainer.current_epoch))
        self.seconds["reference"].append(self.reference.epoch(trainer.current_epoch))
        start = time.perf_counter()
        for _batch in self.loader:
            pass
        self.seconds["loader"].append(time.perf_counter() - start)


class BareLoop:
    """The same steps without Lightning: zero_grad, forward, MSE on scaled labels, backward, step."""

    def __init__(self, cfg: DictConfig) -> None:
        datamodule, module = build(cfg)
        self.net, self.scale = module.net.train(), module.label_scale
        self.channels_last = bool(cfg.model.channels_last)
        if self.channels_last:
            self.net.to(memory_format=torch.channels_last)
        precision = trainer_precision(str(cfg.trainer.precision), str(cfg.trainer.accelerator))
        self.dtype = {"bf16-mixed": torch.bfloat16, "16-mixed": torch.float16}.get(precision)
        optimizer = module.configure_optimizers()
        self.optimizer = optimizer["optimizer"] if isinstance(optimizer, dict) else optimizer
        self.loader = datamodule.train_dataloader()

    def epoch(self, epoch: int) -> float:
        self.loader.sampler.set_epoch(epoch)
        autocast = torch.autocast("cpu", dtype=self.dtype) if self.dtype else contextlib.nullcontext()
        start = time.perf_counter()
        for x, y, _ in self.loader:
            if self.channels_last:
                x = x.contiguous(memory_format=torch.channels_last)
            self.optimizer.zero_grad(set_to_none=True)
            with autocast:
                out = self.net(x)
            loss = torch.nn.functional.mse_loss(out.float(), y / self.scale)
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


def interleaved_epochs(cfg: DictConfig, reference: DictConfig, epochs: int) -> dict[str, list[float]]:
    datamodule, module = build(cfg)
    timer = Interleaved(cfg, reference)
    trainer = hydra.utils.instantiate(
        cfg.trainer,
        precision=trainer_precision(str(cfg.trainer.precision), str(cfg.trainer.accelerator)),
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
        cfgs = {name: config([*args.overrides, *extra], tmp) for name, extra in JOBS.items()}
        reference = next(iter(cfgs.values()))
        frames = len(build(reference)[0].dataset("train"))
        print(f"torch {torch.__version__}; threads {torch.get_num_threads()}; loadavg {os.getloadavg()}")
        print(
            f"train frames {frames}; batch {reference.data.batch_size}; num_workers "
            f"{reference.data.num_workers}; default precision "
            f"{trainer_precision('auto', str(reference.trainer.accelerator))}; epochs {args.epochs} "
            "(first is warm-up)\n"
        )
        runs = {name: interleaved_epochs(cfg, reference, args.epochs) for name, cfg in cfgs.items()}
    header = ("lightning/s", "bare/s", "L / bare", "vs reference", "loader x")
    print(f"{'job':30s} " + " ".join(f"{h:>12s}" for h in header))
    for name, seconds in runs.items():
        rate = frames / statistics.median(seconds["lightning"][1:] or seconds["lightning"])
        bare = frames / statistics.median(seconds["bare loop"][1:] or seconds["bare loop"])
        ratios = [median_ratio(seconds[k], seconds["lightning"]) for k in ("bare loop", "reference")]
        feed = median_ratio(seconds["lightning"], seconds["loader"])
        print(f"{name:30s} {rate:12.1f} {bare:12.1f} {ratios[0]:12.3f} {ratios[1]:12.3f} {feed:12.1f}")
    print(
        "\nL / bare: Lightning's step rate over the bare loop's at the same settings (target >= 0.9);"
        "\nvs reference: the job's Lightning rate over the default spatial bare loop's in the same rounds"
        " (element / spatial = the ratio of this column's rows, target >= 0.8);"
        "\nloader x: the loader alone over the training step rate (target >= 3)."
    )
    print(f"loadavg at end {os.getloadavg()}")


if __name__ == "__main__":
    main()
