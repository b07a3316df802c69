"""Data pipeline throughput: loader from the cache vs the training step, cache build, world rendering.

    python benchmarks/bench_data.py                         # written JPEG fixture log, default workers
    python benchmarks/bench_data.py --root ../shared/data/udacity-sim-sample --workers 2

Rows: frames/s of the train loader reading the uint8 cache (num_workers 0 and --loader-workers, with
and without augmentation), of one training step of the default network (forward + backward + SGD, batch
32), of building the frame cache (decode + crop + resize, worker processes), and of rendering the
synthetic world (plain and with the default condition mix). Prints a table; asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from PIL import Image
from rich.console import Console
from rich.table import Table

import bayesdrive.config  # noqa: F401  (registers the schema)
from bayesdrive.data import DrivingDataModule, LogSource, Vehicle
from bayesdrive.data.augment import Augment
from bayesdrive.data.conditions import Conditions, draw_conditions
from bayesdrive.data.preprocess import Preprocess
from bayesdrive.data.readers import UdacitySim
from bayesdrive.data.splits import SplitSpec
from bayesdrive.data.synthetic import DEFAULT_MIX, curvature_profile, render_frame, road_lateral

CONF = Path(__file__).resolve().parents[1] / "conf"


def fixture_log(folder: Path, n: int) -> Path:
    """A simulator-style log of n 320x160 JPEGs (noise over a gradient: a realistic decode cost)."""
    rng = np.random.default_rng(0)
    (folder / "IMG").mkdir(parents=True)
    rows = []
    for i in range(n):
        img = np.clip(np.linspace(0, 255, 320)[None, :, None] + rng.normal(0, 25, (160, 320, 3)), 0, 255)
        stamp = f"{10 + i // 600:02d}_{i // 10 % 60:02d}_{i % 10 * 100:03d}"  # 10 Hz
        name = f"IMG/center_2016_12_01_13_{stamp}.jpg"
        Image.fromarray(img.astype(np.uint8)).save(folder / name, quality=90)
        rows.append(f"{name}, , , {np.sin(i / 20):.4f}, 0, 0, 20")
    (folder / "driving_log.csv").write_text("\n".join(rows) + "\n")
    return folder


def rate(n: int, seconds: float) -> float:
    return n / seconds if seconds > 0 else float("nan")


def cache_build(root: Path, cache: Path, workers: int) -> tuple[DrivingDataModule, float]:
    source = LogSource(
        reader=UdacitySim(root=str(root)),
        vehicle=Vehicle(),
        preprocess=Preprocess(60, 25),
        split=SplitSpec(block_s=5.0, gap_s=0.5),
        workers=workers,
    )
    dm = DrivingDataModule(source, str(cache))
    t = time.perf_counter()
    dm.setup()
    return dm, time.perf_counter() - t


def loader_rate(dm: DrivingDataModule, workers: int, augment: bool) -> float:
    dm.num_workers, dm.augment = workers, Augment() if augment else None
    loader = dm.train_dataloader()
    n, t = 0, time.perf_counter()
    for x, _, _ in loader:
        n += len(x)
    return rate(n, time.perf_counter() - t)


def train_step_rate(steps: int) -> float:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=["model.optimizer.lr=0.005"])
    module = instantiate(cfg.model)
    opt = module.optimizer_factory(params=module.parameters())
    module.train()
    x, y = torch.randn(32, 3, 66, 200), torch.zeros(32)
    for i in range(steps + 2):  # two warm-up steps
        if i == 2:
            t = time.perf_counter()
        opt.zero_grad()
        torch.nn.functional.mse_loss(module.net(x), y).backward()
        opt.step()
    return rate(32 * steps, time.perf_counter() - t)


def render_rate(n: int, mixed: bool) -> float:
    rng = np.random.default_rng(0)
    heading, left = road_lateral(curvature_profile(2.0 * n + 300, rng))
    look = np.random.default_rng(1)
    t = time.perf_counter()
    for j in range(n):
        cond = draw_conditions(DEFAULT_MIX, look) if mixed else Conditions()
        render_frame(heading, left, 2.0 * j, (66, 200), rng, conditions=cond)
    return rate(n, time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--root", help="a Udacity simulator log folder (default: a written JPEG fixture)")
    p.add_argument("--frames", type=int, default=600, help="frames of the written fixture log")
    p.add_argument("--workers", type=int, default=0, help="decoding processes (0: min(8, cores))")
    p.add_argument("--loader-workers", type=int, default=2)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--render", type=int, default=100)
    args = p.parse_args()
    rows: list[tuple[str, str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.root) if args.root else fixture_log(Path(tmp) / "log", args.frames)
        dm, seconds = cache_build(root, Path(tmp) / "cache", args.workers)
        n = len(dm.frames.labels)
        workers = args.workers or min(8, os.cpu_count() or 1)
        rows.append(
            ("cache build (decode+crop+resize)", f"{n} frames, {workers} processes", rate(n, seconds))
        )
        t = time.perf_counter()
        cache_build(root, Path(tmp) / "cache", args.workers)
        rows.append(("cache reuse (open memory map)", f"{n} frames", rate(n, time.perf_counter() - t)))
        for w in sorted({0, args.loader_workers}):
            for aug in (False, True):
                rows.append(
                    (
                        f"train loader from cache{' + augment' if aug else ''}",
                        f"num_workers={w}",
                        loader_rate(dm, w, aug),
                    )
                )
    rows.append(
        (
            "training step (fwd+bwd+SGD)",
            f"batch 32, {torch.get_num_threads()} threads",
            train_step_rate(args.steps),
        )
    )
    rows.append(("synthetic render, plain world", "66x200", render_rate(args.render, mixed=False)))
    rows.append(("synthetic render, default mix", "66x200", render_rate(args.render, mixed=True)))
    table = Table(title=f"data pipeline, {os.cpu_count()} cores, torch {torch.__version__}")
    for col in ("what", "setting", "frames/s"):
        table.add_column(col, justify="right" if col == "frames/s" else "left")
    for what, setting, value in rows:
        table.add_row(what, setting, f"{value:,.0f}")
    Console().print(table)


if __name__ == "__main__":
    main()
