"""Cost of the novelty scores per frame, beside the MC prediction they sit next to.

    python benchmarks/bench_novelty.py                  # batch 1 and 32, 2,000 training frames, CPU

The paper's network (untrained weights; the cost does not depend on them) with a scorer of the default
settings (`NoveltyConfig`: Mahalanobis, GMM and 10-NN on conv1..conv5 and fc4) fitted on the features of
`--train` frames of the built-in world. Per batch: the MC prediction at T passes through `Predictor`
(the schema's sampler settings), and `Predictor.novelty_columns` (one deterministic pass with the
layer hooks, every score and p-value). Interleaved rounds (bench_mc.interleaved), medians. Also the
scorer's fitting time and size. Prints numbers; asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import torch
from bench_mc import cpu_name, frames, interleaved

from bayesdrive.mc.sampling import SamplerConfig
from bayesdrive.models import SteeringNet
from bayesdrive.models.predictor import Predictor
from bayesdrive.novelty import NoveltyConfig, fit_novelty, layer_features


def run(args: argparse.Namespace) -> None:
    cpu = torch.device("cpu")
    print(f"machine: {cpu_name()}; torch {torch.__version__}; threads {torch.get_num_threads()}; "
          f"loadavg at start {os.getloadavg()}")  # fmt: skip
    torch.manual_seed(args.seed)
    net = SteeringNet(dropout_kind="spatial").eval()
    settings = NoveltyConfig()
    pool = frames(args.train + args.val, cpu)

    def features(x: torch.Tensor) -> dict:
        parts = [layer_features(net, b, settings.layers) for b in x.split(256)]
        return {k: torch.cat([p[k] for p in parts]).double().numpy() for k in settings.layers}

    feats = features(pool)
    train = {k: v[: args.train] for k, v in feats.items()}
    val = {k: v[args.train :] for k, v in feats.items()}
    t0 = time.perf_counter()
    scorer, fit = fit_novelty(settings, train, val, seed=args.seed)
    print(f"fit on {args.train} frames: {time.perf_counter() - t0:.1f} s, {fit['bytes'] / 1e6:.2f} MB, "
          f"GMM components {fit['gmm_components']}\n")  # fmt: skip
    predictor = Predictor(net, mc=SamplerConfig(samples=args.samples), novelty=scorer)
    header = f"{'batch':>5s} {'MC ms/frame':>12s} {'novelty ms/frame':>17s} {'novelty / MC':>13s}"
    print(header)
    print("-" * len(header))
    for batch in args.batches:
        x = pool[:batch]
        fns = {"mc": lambda x=x: predictor.predictive(x), "novelty": lambda x=x: predictor.novelty_columns(x)}
        times, _ = interleaved(fns, cpu, args.rounds)
        mc, nov = (1e3 * statistics.median(times[k]) / batch for k in ("mc", "novelty"))
        print(f"{batch:5d} {mc:12.2f} {nov:17.2f} {100 * nov / mc:12.1f}%")
    print(f"\nloadavg at end {os.getloadavg()}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--train", type=int, default=2000, help="training frames the scorer is fitted on")
    p.add_argument("--val", type=int, default=300)
    p.add_argument("--samples", type=int, default=50, help="T of the MC prediction (the paper's 50)")
    p.add_argument("--batches", type=int, nargs="+", default=[1, 32])
    p.add_argument("--rounds", type=int, default=9)
    p.add_argument("--seed", type=int, default=0)
    run(p.parse_args())


if __name__ == "__main__":
    main()
