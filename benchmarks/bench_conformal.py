"""Cost of online conformal intervals per frame, beside the MC prediction they wrap.

    python benchmarks/bench_conformal.py                  # 100,000 frames, a 1,000-frame pool, CPU

Each tracker (`conformal.kind`, with its `conf/conformal` step) runs `run_tracker` over a synthetic drive
whose noise doubles half-way (so the adaptive ones move), one level, labels without delay;
`conformal_sequence` adds the default two levels and the summary (window coverage, widths, split and MC
comparisons). Beside them, one frame's MC prediction at batch 1 through `Predictor` with the schema's
sampler settings at T passes of the paper's network. Kinds run in interleaved rounds
(bench_mc.interleaved) and the table gives medians. Prints numbers; asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import os
import statistics
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from bench_mc import cpu_name, frames, interleaved
from omegaconf import OmegaConf

from bayesdrive.conformal import ConformalConfig, conformal_sequence
from bayesdrive.conformal.online import build_tracker, run_tracker
from bayesdrive.mc.sampling import SamplerConfig
from bayesdrive.models import SteeringNet
from bayesdrive.models.predictor import Predictor

KINDS = ("split", "aci", "dtaci", "pid")
GROUP = Path(__file__).resolve().parents[1] / "conf" / "conformal"


def settings(kind: str, pool: int) -> ConformalConfig:
    """The config group's option, as `conformal=<kind>` gives it (its step included)."""
    return ConformalConfig(
        **{**OmegaConf.to_container(OmegaConf.load(GROUP / f"{kind}.yaml")), "pool_size": pool}
    )


def drive(n: int, pool: int, seed: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(sequence, calibration): 10 Hz, drives of 10,000 frames, the noise doubling half-way along."""
    rng = np.random.default_rng(seed)
    noise = np.where(np.arange(n) < n // 2, 1.0, 2.0)
    seq = {
        "target": rng.normal(size=n) * noise,
        "mean": np.zeros(n),
        "var": np.full(n, 1.0),
        "drive": (np.arange(n) // 10_000).astype(str),
        "time_s": (np.arange(n) % 10_000) / 10.0,
    }
    calibration = {"target": rng.normal(size=pool), "mean": np.zeros(pool), "var": np.full(pool, 1.0)}
    return seq, calibration


def run(args: argparse.Namespace) -> None:
    cpu = torch.device("cpu")
    print(f"machine: {cpu_name()}; torch {torch.__version__}; threads {torch.get_num_threads()}; "
          f"loadavg at start {os.getloadavg()}")  # fmt: skip
    seq, calibration = drive(args.frames, args.pool, args.seed)
    scores, pool = np.abs(seq["target"]), np.abs(calibration["target"])
    print(f"{args.frames} frames, pool {args.pool}, level 0.95, delay 0; {args.rounds} interleaved rounds\n")

    def tracker(kind: str) -> Callable[[], object]:
        cfg = settings(kind, args.pool)
        return lambda: run_tracker(build_tracker(cfg, pool, 0.95), scores, cfg.delay)

    def sequence(kind: str) -> Callable[[], object]:
        cfg = settings(kind, args.pool)
        return lambda: conformal_sequence(cfg, seq, calibration)

    fns = {f"{kind} tracker": tracker(kind) for kind in KINDS}
    fns |= {f"{kind} conformal_sequence": sequence(kind) for kind in KINDS}
    times, _ = interleaved(fns, cpu, args.rounds, warmup=False)

    torch.manual_seed(args.seed)
    predictor = Predictor(SteeringNet(dropout_kind="spatial").eval(), mc=SamplerConfig(samples=args.samples))
    x = frames(1, cpu)
    mc_times, _ = interleaved({"mc": lambda: predictor.predictive(x)}, cpu, args.mc_rounds)
    mc_us = 1e6 * statistics.median(mc_times["mc"])

    header = f"{'step':34s} {'us/frame':>10s} {'% of MC frame':>14s}"
    print(header)
    print("-" * len(header))
    for name, t in times.items():
        us = 1e6 * statistics.median(t) / args.frames
        print(f"{name:34s} {us:10.2f} {100 * us / mc_us:13.3f}%")
    print(f"{f'MC prediction, batch 1, T={args.samples}':34s} {mc_us:10.0f} {100.0:13.3f}%")
    print(f"\nloadavg at end {os.getloadavg()}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=100_000)
    p.add_argument("--pool", type=int, default=1000, help="validation frames (and conformal.pool_size)")
    p.add_argument("--samples", type=int, default=50, help="T of the MC prediction (the paper's 50)")
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds of every conformal step")
    p.add_argument("--mc-rounds", type=int, default=15)
    p.add_argument("--seed", type=int, default=0)
    run(p.parse_args())


if __name__ == "__main__":
    main()
