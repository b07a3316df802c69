"""data.format=litdata vs local: optimising a split, and the train loader's frames/s from each format.

    python benchmarks/bench_stream.py               # 2000 frames of the built-in synthetic world
    python benchmarks/bench_stream.py --frames 500 --workers 0 2

Rows: `litdata.optimize` of the train split (frames/s written), then one shuffled epoch of the train
loader (batch 32, unaugmented) per DataLoader worker count, streamed through LitData and read from the
local memory-mapped cache, over the same frames. The world is rendered once before timing. Prints a
table; asserts nothing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from bayesdrive.data import DrivingDataModule, SyntheticSource
from bayesdrive.data.streaming import write_split

FRAMES_PER_DRIVE = 100


def rate(n: int, seconds: float) -> float:
    return n / seconds if seconds > 0 else float("nan")


def module(cache: Path, frames: int, fmt: str, workers: int) -> DrivingDataModule:
    source = SyntheticSource(
        train_drives=max(1, frames // FRAMES_PER_DRIVE), val_drives=1, test_drives=1, frames_per_drive=100
    )
    return DrivingDataModule(source, str(cache), batch_size=32, num_workers=workers, format=fmt)


def epoch_rate(dm: DrivingDataModule) -> float:
    loader = dm.train_dataloader()  # the stream is already optimised: only reading is timed
    start, n = time.perf_counter(), 0
    for images, _, _ in loader:
        n += len(images)
    return rate(n, time.perf_counter() - start)


def optimise_rate(dm: DrivingDataModule, folder: Path) -> tuple[int, float]:
    frames = dm.load_frames()
    indices = frames.indices("train")
    folder.mkdir(parents=True)
    start = time.perf_counter()
    write_split(frames, indices, folder / "train")
    return len(indices), rate(len(indices), time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=2000, help="train frames of the synthetic world")
    parser.add_argument("--workers", type=int, nargs="+", default=[0, 2], help="DataLoader worker counts")
    args = parser.parse_args()
    table = Table(title=f"train split, {args.frames} frames of 66x200")
    for column in ("format", "step", "workers", "frames/s"):
        table.add_column(column, justify="right" if column != "format" else "left")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        n, written = optimise_rate(module(cache, args.frames, "local", 0), cache / "bench")
        table.add_row("litdata", f"optimize ({n} frames)", "1", f"{written:,.0f}")
        for workers in args.workers:
            for fmt in ("litdata", "local"):
                dm = module(cache, args.frames, fmt, workers)
                if fmt == "litdata":
                    dm.train_dataloader()  # optimise under the cache outside the timing
                table.add_row(fmt, "read (train epoch)", str(workers), f"{epoch_rate(dm):,.0f}")
    Console().print(table)


if __name__ == "__main__":
    main()
