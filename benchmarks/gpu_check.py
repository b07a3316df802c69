"""GPU check: a short 1-GPU bf16-mixed training of the steering net; prints throughput and metrics.

    python benchmarks/gpu_check.py                      # on a CUDA machine; exits 2 without one
    python benchmarks/gpu_check.py trainer.max_epochs=5 # any train.py override
    python benchmarks/gpu_check.py --cpu debug=fast     # the same code path on CPU (checks the script)

It composes the real `train.py` config (trainer=gpu, bf16-mixed autocast for training, bf16 MC sampling),
runs `bayesdrive.apps.train.train` once, and prints one JSON line with the device, train and MC-evaluation
throughput (frames/s, from CUDA-synchronised epoch timers) and the val/test metrics.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from lightning.pytorch import Callback
from omegaconf import open_dict

import bayesdrive.config  # noqa: F401  (registers the config schema)
from bayesdrive.apps.train import train

ROOT = Path(__file__).resolve().parents[1]
GPU = ("trainer=gpu", "trainer.precision=bf16-mixed", "mc.precision=bf16")
CPU = ("trainer=cpu", "trainer.precision=bf16-mixed", "mc.precision=bf16")
# A world of 1600 training frames, 3 epochs, T=50 on 400 val and 400 test frames.
DEFAULTS = (
    "logger=none",
    "callbacks=none",
    "trainer.max_epochs=3",
    "trainer.enable_progress_bar=false",
    "data.source.train_drives=16",
    "data.source.val_drives=4",
    "data.source.test_drives=4",
    "data.batch_size=64",
    "data.eval_batch_size=200",
    "mc.samples=50",
    "mc.val_samples=10",
)
TIMINGS: dict[str, list[tuple[int, float]]] = {}  # stage -> [(frames, seconds)] per epoch


class Throughput(Callback):
    """Frames and wall time of every train / validation / test epoch (synchronised on CUDA)."""

    def __init__(self) -> None:
        self.frames, self.started = 0, 0.0

    def _start(self, *_: Any) -> None:
        if torch.cuda.is_available():
            torch.cuda.synchronize()
        self.frames, self.started = 0, time.perf_counter()

    def _count(self, trainer: Any, module: Any, outputs: Any, batch: Any, *_: Any) -> None:
        self.frames += len(batch[0])

    def _stop(self, stage: str) -> None:
        if torch.cuda.is_available():
            torch.cuda.synchronize()
        TIMINGS.setdefault(stage, []).append((self.frames, time.perf_counter() - self.started))

    on_train_epoch_start = on_validation_epoch_start = on_test_epoch_start = _start
    on_train_batch_end = on_validation_batch_end = on_test_batch_end = _count

    def on_train_epoch_end(self, trainer: Any, module: Any) -> None:
        self._stop("train")

    def on_validation_epoch_end(self, trainer: Any, module: Any) -> None:
        self._stop("val_fit" if trainer.state.fn == "fit" else "val")

    def on_test_epoch_end(self, trainer: Any, module: Any) -> None:
        self._stop("test")


def _config(overrides: list[str], output_dir: Path):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=overrides, return_hydra_config=True)
    HydraConfig().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.output_dir = str(output_dir)
        cfg.callbacks = {"throughput": {"_target_": f"{__name__}.Throughput"}}
        del cfg.hydra
    return cfg


def _rate(stage: str, skip_first: bool) -> float | None:
    runs = TIMINGS.get(stage, [])[1 if skip_first and len(TIMINGS.get(stage, [])) > 1 else 0 :]
    frames, seconds = sum(f for f, _ in runs), sum(s for _, s in runs)
    return round(frames / seconds, 1) if seconds else None


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--cpu", action="store_true", help="run on CPU (checks the script, not a GPU)")
    args, overrides = parser.parse_known_args()
    if not args.cpu and not torch.cuda.is_available():
        print("error: no CUDA device (use --cpu to check the script on CPU)", file=sys.stderr)
        return 2
    device = "cpu" if args.cpu else torch.cuda.get_device_name(0)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = _config([*(CPU if args.cpu else GPU), *DEFAULTS, *overrides], Path(tmp))
        started = time.perf_counter()
        record = train(cfg)
        wall = time.perf_counter() - started
    samples, eval_rate = int(cfg.mc.samples), _rate("test", skip_first=False)
    cuda = torch.cuda.is_available()
    report = {
        "device": device,
        "torch": torch.__version__,
        "bf16_supported": bool(cuda and torch.cuda.is_bf16_supported()),
        "status": record["status"],
        "train_frames_per_s": _rate("train", skip_first=True),  # first epoch pays cudnn autotuning
        "mc_eval_frames_per_s": eval_rate,
        "mc_eval_passes_per_s": None if eval_rate is None else round(eval_rate * samples, 1),
        "mc_samples": samples,
        "epochs": record.get("convergence", {}).get("epochs"),
        "wall_s": round(wall, 1),
        "peak_gpu_mem_mib": round(torch.cuda.max_memory_allocated() / 2**20, 1) if cuda else None,
        "val": {k: record.get("val", {}).get(k) for k in ("rmse", "nll", "spearman", "coverage_95", "n")},
        "test": {k: record.get("test", {}).get(k) for k in ("rmse", "nll", "spearman", "coverage_95", "n")},
        "baselines": record.get("baselines", {}).get("test"),
    }
    print(json.dumps(report))
    return 0 if record["status"] == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
