"""The worst and 5th-percentile window coverage a perfect interval would show on a job's test frames.

    python scripts/conformal_window_reference.py outputs/sweeps/conformal-world/0

A 10 s window of sparse frames holds few of them: on the built-in world's held-out test frames (26 drives,
a median of 20 frames a window) two misses in one window are likely somewhere. This draws the hits of an
exact 95% interval (iid Bernoulli(0.95)) on the job's own test frames, in time order, with the windows
`conformal.summary.window_coverage` reads, and prints what its worst and 5th-percentile windows are.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from bayesdrive.conformal.summary import time_order, window_coverage
from bayesdrive.data.datamodule import build_datamodule


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "job", type=Path, help="a train.py job folder (its .hydra/config.yaml, predictions/test.npz)"
    )
    parser.add_argument("--level", type=float, default=0.95)
    parser.add_argument("--window-s", type=float, default=None, help="default: the job's conformal.window_s")
    parser.add_argument("--draws", type=int, default=500)
    args = parser.parse_args()
    cfg = OmegaConf.load(args.job / ".hydra" / "config.yaml")
    window_s = cfg.conformal.window_s if args.window_s is None else args.window_s
    frames = build_datamodule(cfg.data).load_frames()
    index = np.load(args.job / "predictions" / "test.npz")["index"]
    drive, time_s = frames.drive[index], frames.time_s[index]
    order = time_order(drive, time_s)
    drive, time_s = drive[order], time_s[order]
    rng = np.random.default_rng(0)
    rolling = [
        window_coverage(rng.random(len(order)) < args.level, drive, time_s, window_s)
        for _ in range(args.draws)
    ]
    for name, values in (
        ("worst", [np.nanmin(r) for r in rolling]),
        ("5th pct", [np.nanpercentile(r, 5) for r in rolling]),
    ):
        lo, mid, hi = np.quantile(values, [0.05, 0.5, 0.95])
        print(
            f"{name} {window_s:g} s window of a perfect {args.level:g} interval: "
            f"median {mid:.3f} [5-95%: {lo:.3f}, {hi:.3f}]"
        )
    print(
        f"P(worst >= 0.80) = {np.mean([np.nanmin(r) >= 0.8 for r in rolling]):.3f} over {len(order)} frames"
    )


if __name__ == "__main__":
    main()
