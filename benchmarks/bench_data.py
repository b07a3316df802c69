"""Data pipeline throughput: loader from the cache vs the training step, cache build, world rendering.

    python benchmarks/bench_data.py                         # written JPEG fixture log, default workers
    python benchmarks/bench_data.py --root ../shared/data/udacity-sim-sample --workers 2
    python benchmarks/bench_data.py --scale 10000 50000 200000 --scale-dir /tmp/scale   # the log's size

Scale mode writes a Udacity Challenge 2 log (evaluation layout, 640x480 JPEGs, hard links to a pool of
real frames from ../shared/data when present, else written ones) of each size and reports, per size: the
index read and check, the cache build's peak memory and frames/s against the decoder's own rate times the
processes, a build killed half-way and resumed, and the loader from the memory map against the step.

Rows: frames/s of the train loader reading the uint8 cache (num_workers 0 and --loader-workers, with
and without augmentation), of one training step of the default network (forward + backward + SGD, batch
32), of building the frame cache (decode + crop + resize, worker processes), and of rendering the
synthetic world (plain and with the default condition mix). Prints a table; asserts nothing.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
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
from bayesdrive.data.logsource import decode, refs_digest
from bayesdrive.data.preprocess import Preprocess
from bayesdrive.data.readers import UdacityCh2, UdacitySim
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


def loader_rate(dm: DrivingDataModule, workers: int, augment: bool, batches: int | None = None) -> float:
    dm.num_workers, dm.augment = workers, Augment() if augment else None
    loader = iter(dm.train_dataloader())
    next(loader)  # workers started
    n, t = 0, time.perf_counter()
    for k, (x, _, _) in enumerate(loader):
        n += len(x)
        if batches is not None and k + 1 >= batches:
            break
    return rate(n, time.perf_counter() - t)


def train_step_rate(steps: int, bf16: bool = False) -> float:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=["model.optimizer.lr=0.005"])
    module = instantiate(cfg.model)
    opt = module.optimizer_factory(params=module.parameters())
    module.train()
    x, y = torch.randn(32, 3, 66, 200), torch.zeros(32)
    if bf16:
        module, x = module.to(memory_format=torch.channels_last), x.to(memory_format=torch.channels_last)
    for i in range(steps + 2):  # two warm-up steps
        if i == 2:
            t = time.perf_counter()
        opt.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = torch.nn.functional.mse_loss(module.net(x).float(), y)
        loss.backward()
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


POOL = Path(__file__).resolve().parents[2] / "shared" / "data" / "udacity-ch2-first-half" / "center"
CH2_CROP = Preprocess(240, 40)


def ch2_log(root: Path, n: int, pool: list[Path]) -> Path:
    """`CH2_final_evaluation.csv` + center/<stamp>.jpg at 20 Hz, each image a hard link into `pool`."""
    (root / "center").mkdir(parents=True)
    lines = ["frame_id,steering_angle,public"]
    for i in range(n):
        stamp = 1479425441182877835 + i * 50_000_000
        os.link(pool[i % len(pool)], root / "center" / f"{stamp}.jpg")
        lines.append(f"{stamp},{0.2 * np.sin(i / 50):.4f},1")
    (root / "CH2_final_evaluation.csv").write_text("\n".join(lines) + "\n")
    return root


def jpeg_pool(folder: Path) -> list[Path]:
    if POOL.is_dir():
        return sorted(POOL.glob("*.jpg"))
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    files = []
    for i in range(200):
        img = np.clip(np.linspace(0, 255, 640)[None, :, None] + rng.normal(0, 25, (480, 640, 3)), 0, 255)
        files.append(folder / f"{i}.jpg")
        Image.fromarray(img.astype(np.uint8)).save(files[-1], quality=90)
    return files


def ch2_source(root: Path, workers: int, draft: bool = False) -> LogSource:
    return LogSource(
        reader=UdacityCh2(root=str(root)),
        vehicle=Vehicle(),
        preprocess=CH2_CROP,
        split=SplitSpec(block_s=20.0, gap_s=2.0),
        workers=workers,
        draft=draft,
    )


BUILD = """
import json, resource, sys, time
sys.path.insert(0, {bench!r})
from bench_data import ch2_source
t = time.perf_counter()
frames = ch2_source({root!r}, {workers}, {draft}).load({cache!r})
open({out!r}, "w").write(json.dumps({{"seconds": time.perf_counter() - t, "frames": len(frames.labels),
    "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    "worker_rss_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}}))
"""


def build_process(root: Path, cache: Path, workers: int, draft: bool = False) -> subprocess.Popen:
    """The build in a fresh process; it writes its numbers to `<cache>.json`."""
    code = BUILD.format(
        bench=str(Path(__file__).parent),
        root=str(root),
        workers=workers,
        draft=draft,
        cache=str(cache),
        out=f"{cache}.json",
    )
    return subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )


def tree_pss_mb(pid: int) -> float:
    """Proportional set size of a process and its children (shared pages counted once overall)."""
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            for line in Path(f"/proc/{p}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total += int(line.split()[1]) / 1024
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return total


def build_in_process(root: Path, cache: Path, workers: int, draft: bool = False) -> dict:
    """A cold build in a fresh process: its seconds and the peak memory of its process tree."""
    proc = build_process(root, cache, workers, draft)
    peak = 0.0
    while proc.poll() is None:
        peak = max(peak, tree_pss_mb(proc.pid))
        time.sleep(0.1)
    if proc.returncode:
        raise SystemExit(f"cache build of {root} failed (exit {proc.returncode})")
    return json.loads(Path(f"{cache}.json").read_text()) | {"pss_mb": peak}


def killed_and_resumed(root: Path, cache: Path, workers: int) -> float:
    """Seconds of a build SIGKILLed once half its chunks are done, plus its resumption."""
    t = time.perf_counter()
    proc = build_process(root, cache, workers)
    chunks = -(-len(UdacityCh2(root=str(root)).read().refs) // 1024)
    while proc.poll() is None:
        done = list(cache.glob(".*.partial/frames.chunks/*.json"))
        if len(done) >= chunks // 2:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.05)
    proc.wait()
    build_in_process(root, cache, workers)
    return time.perf_counter() - t


def entry_digest(cache: Path) -> str:
    (entry,) = [p for p in cache.iterdir() if p.is_dir()]
    h = hashlib.sha256()
    for name in ("frames.npy", "ok.npy", "reason.npy", "spec.json"):
        with open(entry / name, "rb") as f:
            while block := f.read(1 << 24):
                h.update(block)
    return h.hexdigest()[:16]


def decoder_rate(root: Path, n: int, draft: bool = False) -> float:
    refs = UdacityCh2(root=str(root)).read().refs[:n]
    t = time.perf_counter()
    for ref in refs:
        decode(ref, CH2_CROP, draft)
    return rate(len(refs), time.perf_counter() - t)


def scale_rows(sizes: list[int], folder: Path, workers: int, resume_at: int) -> list[tuple[str, str, str]]:
    pool = jpeg_pool(folder / "pool")
    workers = workers or min(8, os.cpu_count() or 1)
    rows = []
    probe = ch2_log(folder / "probe", 1000, pool)
    rows.append(
        (
            "decoder, one process, data.source.draft=true",
            "JPEG at 1/2",
            f"{decoder_rate(probe, 1000, True):,.0f} frames/s",
        )
    )
    for n in sizes:
        root = ch2_log(folder / f"log{n}", n, pool)
        t = time.perf_counter()
        refs = UdacityCh2(root=str(root)).read().refs
        read = time.perf_counter() - t
        refs_digest(refs)
        rows.append(
            (
                f"index read + file check + refs digest, N={n:,}",
                "",
                f"{read:.1f} + {time.perf_counter() - t - read:.1f} s",
            )
        )
        single = decoder_rate(probe, 1000)  # just before the build: the machine's rate drifts
        built = build_in_process(root, folder / f"cache{n}", workers)
        ratio = built["frames"] / built["seconds"] / (single * workers)
        rows.append((f"decoder, one process, N={n:,}", "640x480 -> 200x66, full", f"{single:,.0f} frames/s"))
        rows.append(
            (
                f"cache build, N={n:,}",
                f"{workers} processes",
                f"{built['frames'] / built['seconds']:,.0f} frames/s ({ratio:.2f} of {workers}x the decoder)",
            )
        )
        rows.append(
            (
                f"  peak memory of the build, N={n:,}",
                "all processes (PSS); main / a worker (RSS)",
                f"{built['pss_mb']:,.0f} MB; {built['rss_mb']:,.0f} / {built['worker_rss_mb']:,.0f} MB",
            )
        )
        if n == resume_at:
            seconds = killed_and_resumed(root, folder / f"resumed{n}", workers)
            same = entry_digest(folder / f"resumed{n}") == entry_digest(folder / f"cache{n}")
            rows.append(
                (
                    f"  killed half-way + resumed, N={n:,}",
                    "total / uninterrupted",
                    f"{seconds / built['seconds']:.2f}x, entry {'identical' if same else 'DIFFERENT'}",
                )
            )
            shutil.rmtree(folder / f"resumed{n}")
        if n == max(sizes):
            dm = DrivingDataModule(ch2_source(root, workers), str(folder / f"cache{n}"), batch_size=32)
            dm.setup()
            for w in (0, 2):
                rows.append(
                    (
                        f"train loader from the memory map, N={n:,}",
                        f"num_workers={w}",
                        f"{loader_rate(dm, w, False, batches=300):,.0f} frames/s",
                    )
                )
            rows.append(
                (
                    f"train loader + augment, N={n:,}",
                    "num_workers=2",
                    f"{loader_rate(dm, 2, True, batches=300):,.0f} frames/s",
                )
            )
        shutil.rmtree(root)
        shutil.rmtree(folder / f"cache{n}")
    shutil.rmtree(folder / "probe")
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--root", help="a Udacity simulator log folder (default: a written JPEG fixture)")
    p.add_argument("--frames", type=int, default=600, help="frames of the written fixture log")
    p.add_argument("--workers", type=int, default=0, help="decoding processes (0: min(8, cores))")
    p.add_argument("--loader-workers", type=int, default=2)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--render", type=int, default=100)
    p.add_argument("--scale", type=int, nargs="*", help="log sizes (frames) of the scale mode")
    p.add_argument("--scale-dir", default=None, help="where the scale mode writes its logs and caches")
    p.add_argument("--resume-at", type=int, default=None, help="size of the killed-and-resumed build")
    args = p.parse_args()
    if args.scale:
        with tempfile.TemporaryDirectory(dir=args.scale_dir) as tmp:
            resume_at = args.resume_at or sorted(args.scale)[len(args.scale) // 2]
            rows = scale_rows(sorted(args.scale), Path(tmp), args.workers, resume_at)
            step = train_step_rate(args.steps)
            rows.append(("training step (fwd+bwd+SGD), fp32", "batch 32", f"{step:,.0f} frames/s"))
            rows.append(
                (
                    "training step, bf16 autocast + channels_last",
                    "batch 32",
                    f"{train_step_rate(args.steps, bf16=True):,.0f} frames/s",
                )
            )
            disk = shutil.disk_usage(tmp)
        table = Table(
            title=f"data path at scale, {os.cpu_count()} cores, "
            f"disk {disk.total / 2**30:.0f} GiB ({args.scale_dir or tempfile.gettempdir()})"
        )
        for col in ("what", "setting", "value"):
            table.add_column(col)
        for row in rows:
            table.add_row(*row)
        Console().print(table)
        return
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
