"""Choose the conformal trackers' step sizes on validation frames only: no test frame is read.

    python scripts/conformal_steps.py outputs/sweeps/conformal-ch2 outputs/sweeps/conformal-world

Each checkpoint holds its final validation predictions (in time order: its validation block). The first
half of them calibrates, the tracker runs along the second half, for every step of the grid; a step's
loss is |coverage - level| + the shortfall of the worst window below `--floor` + the fraction of frames
whose interval is unbounded (it says nothing there: an unbounded interval is the cheapest way to cover),
averaged over the checkpoints. Losses within one frame's coverage (1 / the shortest second half) of the
smallest are ties, a difference the data cannot resolve: of those, the narrowest intervals win. Prints the
table and the choice.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import torch

from bayesdrive.conformal import ConformalConfig, conformal_sequence, level_key
from bayesdrive.conformal.summary import time_order
from bayesdrive.models.checkpoints import find_checkpoints
from bayesdrive.models.module import calibration_arrays

GRID = {
    "aci": [0.002, 0.005, 0.01, 0.02, 0.05, 0.1],
    "pid": [0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
    "dtaci": [None],
}


def halves(path: str) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    state = torch.load(path, map_location="cpu", weights_only=True)["bayesdrive"]
    frames = calibration_arrays(state["calibration"])
    order = time_order(frames["drive"], frames["time_s"])
    frames = {k: v[order] for k, v in frames.items()}
    cut = len(order) // 2
    return {k: v[:cut] for k, v in frames.items()}, {k: v[cut:] for k, v in frames.items()}


def _loss(summary: dict, key: str, level: float, floor: float) -> float:
    shortfall = max(0.0, floor - summary[f"window_min_{key}"])
    return abs(summary[f"coverage_{key}"] - level) + shortfall + summary[f"unbounded_{key}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+")
    parser.add_argument("--level", type=float, default=0.95)
    parser.add_argument("--window-s", type=float, default=5.0, help="validation halves are short")
    parser.add_argument("--floor", type=float, default=0.80, help="the worst window's target")
    args = parser.parse_args()
    checkpoints = [str(c) for d in args.dirs for c in find_checkpoints(d)]
    data = [halves(c) for c in checkpoints]
    key = level_key(args.level)
    base = ConformalConfig(levels=[args.level], window_s=args.window_s)
    tie = 1.0 / min(len(seq["target"]) for _, seq in data)
    print(
        f"{len(data)} checkpoints; level {args.level}, window {args.window_s:g} s, floor {args.floor}, "
        f"ties within {tie:.4f}"
    )
    print(
        f"{'kind':6s} {'step':>7s} {'coverage':>9s} {'worst':>7s} {'unbounded':>9s} {'width/split':>11s} "
        f"{'loss':>7s}"
    )
    for kind, steps in GRID.items():
        rows = []
        for step in steps:
            cfg = replace(base, kind=kind, **({"step": step} if step else {}))
            out = [conformal_sequence(cfg, seq, cal)[1] for cal, seq in data]
            cov = np.mean([o[f"coverage_{key}"] for o in out])
            worst = np.mean([o[f"window_min_{key}"] for o in out])
            unbounded = np.mean([o[f"unbounded_{key}"] for o in out])
            width = np.mean([o[f"width_vs_split_{key}"] or np.nan for o in out])
            loss = np.mean([_loss(o, key, args.level, args.floor) for o in out])
            rows.append((loss, width, step))
            print(
                f"{kind:6s} {step or '-':>7} {cov:9.3f} {worst:7.3f} {unbounded:9.3f} {width:11.3f} "
                f"{loss:7.4f}"
            )
        smallest = min(r[0] for r in rows)
        best = min((r for r in rows if r[0] <= smallest + tie), key=lambda r: r[1])
        print(f"  -> {kind}: step {best[2]}")


if __name__ == "__main__":
    main()
