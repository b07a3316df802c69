"""Inference cost of each uncertainty method: frames/s at its natural sample count, per-pass cost ratio.

    python benchmarks/bench_methods.py                 # CPU, batch 1 and 64
    python benchmarks/bench_methods.py --device cuda

Each method runs through `Predictor.predictive` with the schema's default sampler settings (what
training's test pass, evaluate.py and drive.py run): the MC methods at T passes of the paper's network
with its spatial dropout, the ensemble at M members without dropout (one pass of the batched members) and
with dropout (T passes of every member). Variants run in interleaved rounds (bench_mc.interleaved) and the
table gives medians; `x mc_dropout` is the time relative to plain MC dropout at the same T and batch,
i.e. a head's cost per pass. Prints numbers; asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import os
import statistics
from collections.abc import Callable

import torch
from bench_mc import cpu_name, frames, interleaved

from bayesdrive.mc.sampling import SamplerConfig
from bayesdrive.methods import Ensemble, Evidential, GaussianHead, MCDropout, Method, Mixture
from bayesdrive.models import SteeringNet
from bayesdrive.models.predictor import Predictor


def predictors(samples: int, members: int, device: torch.device) -> dict[str, tuple[Predictor, int]]:
    """name -> (predictor, passes of the network per frame)."""
    spatial: list[tuple[str, Method, str, int]] = [
        ("mc_dropout", MCDropout(), "spatial", samples),
        ("gaussian_head", GaussianHead(), "spatial", samples),
        ("evidential", Evidential(), "spatial", samples),
        ("mixture K=3", Mixture(components=3), "spatial", samples),
        (f"ensemble M={members}", Ensemble(members=members), "none", 1),
        (f"ensemble M={members} + dropout", Ensemble(members=members), "spatial", max(1, samples // members)),
    ]
    out = {}
    for name, method, dropout, t in spatial:
        torch.manual_seed(0)
        net = method.adapt(SteeringNet(dropout_kind=dropout)).to(device).eval()
        out[name] = (Predictor(net, mc=SamplerConfig(samples=t), method=method), t)
    return out


def run(args: argparse.Namespace) -> None:
    device = torch.device(args.device)
    model = torch.cuda.get_device_name(device) if device.type == "cuda" else cpu_name()
    print(f"machine: {model}; torch {torch.__version__}; threads {torch.get_num_threads()}; "
          f"loadavg at start {os.getloadavg()}")  # fmt: skip
    print(f"sampler: SamplerConfig() defaults; {args.rounds} interleaved rounds per batch size (median)\n")
    header = (
        f"{'method':28s} {'passes':>6s} {'batch':>5s} {'frames/s':>9s} {'ms/call':>8s} {'x mc_dropout':>12s}"
    )
    print(header)
    print("-" * len(header))
    preds = predictors(args.samples, args.members, device)
    for batch in args.batch:
        x = frames(batch, device)
        fns: dict[str, Callable[[], object]] = {
            name: (lambda p=p, x=x: p.predictive(x)) for name, (p, _) in preds.items()
        }
        times, _ = interleaved(fns, device, args.rounds)
        base = statistics.median(times["mc_dropout"])
        for name, (_, t) in preds.items():
            s = statistics.median(times[name])
            print(f"{name:28s} {t:6d} {batch:5d} {batch / s:9.1f} {1e3 * s:8.2f} {s / base:12.2f}")
    print(f"\nloadavg at end {os.getloadavg()}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cpu")
    p.add_argument("--samples", type=int, default=50, help="T of the MC methods (the paper's 50)")
    p.add_argument("--members", type=int, default=5)
    p.add_argument("--batch", type=int, nargs="+", default=[1, 64])
    p.add_argument("--rounds", type=int, default=15)
    run(p.parse_args())


if __name__ == "__main__":
    main()
