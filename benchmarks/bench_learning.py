"""How fast the steering net leaves the predict-zero baseline, per optimiser, dropout and curriculum.

A bare PyTorch loop over the default built-in world (no Lightning, no MC): every 50 steps it prints the
deterministic val RMSE beside the predict-zero RMSE. This is the measurement behind the default optimiser
and dropout curriculum (docs/EXPERIMENTS.md).

    python benchmarks/bench_learning.py --dropout spatial --optimizer adam --lr 1e-3 --warmup-steps 150
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from bayesdrive.data import SyntheticSource
from bayesdrive.mc.dropout import stochastic_layers
from bayesdrive.models import SteeringNet


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dropout", default="spatial")
    p.add_argument("--optimizer", choices=("adam", "sgd"), default="adam")
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--steps", type=int, default=450)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--warmup-steps", type=int, default=0, help="steps without noise, then a ramp")
    p.add_argument("--cache-dir", default=os.environ.get("BAYESDRIVE_CACHE", ".cache"))
    args = p.parse_args()

    frames = SyntheticSource().load(args.cache_dir)
    train, val = frames.indices("train"), frames.indices("val")
    x = torch.from_numpy(np.array(frames.images)).permute(0, 3, 1, 2).float().div_(127.5).sub_(1.0)
    y = torch.from_numpy(np.array(frames.labels)).float()
    scale = y[train].pow(2).mean().sqrt()
    torch.manual_seed(0)
    net = SteeringNet(dropout_kind=args.dropout)
    if args.optimizer == "adam":
        opt: torch.optim.Optimizer = torch.optim.Adam(net.parameters(), lr=args.lr)
    else:
        opt = torch.optim.SGD(net.parameters(), lr=args.lr, momentum=0.9, nesterov=True)
    zero = y[val].pow(2).mean().sqrt().item()
    print(f"# {vars(args)}  predict-zero val RMSE {zero:.5f}")
    start = time.time()
    for step in range(args.steps):
        if args.warmup_steps:
            ramp = min(1.0, max(0.0, (step - args.warmup_steps) / args.warmup_steps))
            for layer in stochastic_layers(net):
                layer.warmup = ramp
        idx = train[torch.randint(len(train), (args.batch_size,))]
        net.train()
        loss = (net(x[idx]) - y[idx] / scale).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step % 50 == 49:
            net.eval()
            with torch.no_grad():
                rmse = (net(x[val]) * scale - y[val]).pow(2).mean().sqrt().item()
            elapsed = time.time() - start
            print(f"step {step + 1:4d}  val RMSE {rmse:.5f}  ({rmse / zero:.2f} of zero)  {elapsed:.0f} s")


if __name__ == "__main__":
    main()
