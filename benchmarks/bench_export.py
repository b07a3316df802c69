"""The exported car predictor: frames/s in ONNX Runtime and TorchScript, factored against repeated conv2.

    python benchmarks/bench_export.py                  # T=50, batch 1
    python benchmarks/bench_export.py --samples 10 50 --batch 1 8

Each exported graph holds the T passes (see src/bayesdrive/apps/export.py). `repeated` is the same graph with
conv2 run on all T copies; `factored` (the export's default under spatial dropout) runs conv2's
per-channel partials once per frame. The eager production sampler (`mc_samples`, config defaults) is
timed in the same interleaved rounds for reference. Prints a table; asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import onnxruntime as ort
import torch
from bench_mc import cpu_name, frames, interleaved

from bayesdrive.apps.export import MCPredictor, export
from bayesdrive.mc.sampling import mc_samples
from bayesdrive.models import SteeringNet


def runners(net: SteeringNet, samples: int, tmp: Path, threads: int) -> dict[str, Callable]:
    """name -> fn(x) for every exported variant."""
    out = {}
    for factored in (False, True):
        model = MCPredictor(net, samples)
        model.factored = factored and model.factored
        tag = "factored" if model.factored else "repeated"
        onnx = export(model, tmp / f"{tag}{samples}.onnx", "onnx")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        session = ort.InferenceSession(str(onnx), opts, providers=["CPUExecutionProvider"])
        out[f"onnxruntime {tag}"] = lambda x, s=session: s.run(None, {"frames": x.numpy()})
        scripted = torch.jit.load(str(export(model, tmp / f"{tag}{samples}.pt", "torchscript")))
        out[f"torchscript {tag}"] = lambda x, m=scripted: m(x)
    return out


def cell(net: SteeringNet, exported: dict[str, Callable], samples: int, batch: int, repeats: int) -> None:
    x = frames(batch, torch.device("cpu"))
    fns = {EAGER: lambda: mc_samples(net, x, samples, precision="auto", channels_last=True)}
    fns |= {name: (lambda run=run: run(x)) for name, run in exported.items()}
    times, _ = interleaved(fns, torch.device("cpu"), repeats)
    for name, t in times.items():
        ratio = statistics.median(e / v for e, v in zip(times[EAGER], t, strict=True))
        fps = batch / statistics.median(t)
        print(f"{name:26s} {samples:4d} {batch:5d} {fps:9.2f} {ratio:8.2f}", flush=True)


EAGER = "eager mc_samples (default)"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, nargs="+", default=[50])
    p.add_argument("--batch", type=int, nargs="+", default=[1])
    p.add_argument("--repeats", type=int, default=9, help="interleaved timing rounds per cell (median)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    torch.manual_seed(args.seed)
    net = SteeringNet().eval()
    threads = torch.get_num_threads()
    versions = f"torch {torch.__version__}; onnxruntime {ort.__version__}"
    print(f"machine: {cpu_name()}; {versions}; threads {threads}")
    print(f"{'variant':26s} {'T':>4s} {'batch':>5s} {'frames/s':>9s} {'x eager':>8s}")
    with tempfile.TemporaryDirectory() as tmp, torch.no_grad():
        for samples in args.samples:
            exported = runners(net, samples, Path(tmp), threads)
            for batch in args.batch:
                cell(net, exported, samples, batch, args.repeats)
    print(f"loadavg at end {os.getloadavg()}")


if __name__ == "__main__":
    sys.exit(main())
