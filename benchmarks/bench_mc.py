"""MC-dropout sampler throughput: frames/s per variant, fraction of the machine's matmul peak, accuracy.

    python benchmarks/bench_mc.py                        # CPU, T in {10, 50, 100}, batch 1 and 64
    python benchmarks/bench_mc.py --device cuda          # GPU (bf16/fp16, timed with CUDA events)
    python benchmarks/bench_mc.py --compile              # adds the torch.compile variant (slow to build)

Every fast variant is compared with the fp32 reference (`batched` fp32, NCHW) run from the same seed,
so both see the same masks; the naive loop draws its own masks and is timed only. Prints a table; asserts
nothing about speed.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from bayesdrive.data import SyntheticSource
from bayesdrive.mc.dropout import mc_dropout
from bayesdrive.mc.sampling import (
    Layer,
    SamplerConfig,
    declared_layers,
    factored_applies,
    mc_samples,
    resolve_algorithm,
    resolve_precision,
)
from bayesdrive.models import SteeringNet
from bayesdrive.models.predictor import Predictor


@dataclass(frozen=True)
class Variant:
    name: str
    algorithm: str  # naive | batched | factored
    precision: str = "fp32"
    channels_last: bool = False
    compile: bool = False
    production: bool = False  # through Predictor with the schema's default sampler settings


def production_variant(net: nn.Module, device: torch.device) -> Variant:
    """What training, evaluation and driving run by default: `Predictor` with `SamplerConfig()`."""
    mc = SamplerConfig()
    dtype = resolve_precision(mc.precision, device)
    precision = {torch.bfloat16: "bf16", torch.float16: "fp16"}.get(dtype, "fp32")  # type: ignore[arg-type]
    algorithm = resolve_algorithm(mc.algorithm, net)
    cl = " cl" if mc.channels_last else ""
    name = f"predictor ({algorithm} {precision}{cl})"
    return Variant(name, algorithm, precision, mc.channels_last, production=True)


def variants(low: str, compile: bool) -> list[Variant]:
    out = [
        Variant("naive loop fp32", "naive"),
        Variant("batched fp32", "batched"),
        Variant("batched fp32 cl", "batched", channels_last=True),
        Variant(f"batched {low} cl", "batched", low, True),
        Variant("factored fp32", "factored"),
        Variant("factored fp32 cl", "factored", channels_last=True),
        Variant(f"factored {low} cl", "factored", low, True),
    ]
    if compile:
        out += [
            Variant(f"batched {low} cl compile", "batched", low, True, True),
            Variant(f"factored {low} cl compile", "factored", low, True, True),
        ]
    return out


# ---- FLOPs ---------------------------------------------------------------------------------------------
def layer_flops(layers: list[Layer], hw: tuple[int, int]) -> list[float]:
    """Multiply-add FLOPs (2 per MAC) of each layer for one pass of one frame."""
    flops = []
    for layer in layers:
        op = layer.op
        if isinstance(op, nn.Conv2d):
            hw = tuple(
                (hw[i] + 2 * op.padding[i] - op.dilation[i] * (op.kernel_size[i] - 1) - 1) // op.stride[i] + 1
                for i in range(2)
            )
            macs = op.out_channels * op.in_channels // op.groups * op.kernel_size[0] * op.kernel_size[1]
            flops.append(2.0 * macs * hw[0] * hw[1])
        else:
            flops.append(2.0 * op.in_features * op.out_features)
    return flops


def variant_flops(v: Variant, layers: list[Layer], hw: tuple[int, int], samples: int) -> float:
    """FLOPs per frame that the variant actually executes for T passes."""
    f = layer_flops(layers, hw)
    if v.algorithm == "naive":
        return samples * sum(f)
    if v.algorithm == "batched":
        return f[0] + samples * sum(f[1:])
    kh, kw = layers[1].op.kernel_size
    mix = f[1] / (kh * kw)  # the (T x Cin) @ (Cin x H*W*O) mask-weighted sum of the partials
    return f[0] + f[1] + samples * (mix + sum(f[2:]))


# ---- timing --------------------------------------------------------------------------------------------
def seconds(fn: Callable[[], object], device: torch.device) -> float:
    """Wall seconds of one call (CUDA events on a GPU)."""
    if device.type != "cuda":
        t0 = time.perf_counter()
        fn()
        return time.perf_counter() - t0
    start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
    start.record()
    fn()
    end.record()
    torch.cuda.synchronize()
    return start.elapsed_time(end) / 1e3


def interleaved(
    fns: dict[str, Callable[[], object]], device: torch.device, rounds: int, warmup: bool = True
) -> tuple[dict[str, list[float]], dict[str, float]]:
    """Per-round seconds of every fn, and each fn's warm-up seconds.

    The fns run in turn, one call each per round, in an order that rotates from round to round: on a
    shared VM the machine's speed drifts (2x within minutes on this project's), and interleaving makes
    the drift slow every variant alike, so per-round ratios stay meaningful.
    """
    names = list(fns)
    warm = {n: seconds(fns[n], device) if warmup else 0.0 for n in names}
    times: dict[str, list[float]] = {n: [] for n in names}
    for r in range(rounds):
        for n in names[r % len(names) :] + names[: r % len(names)]:
            times[n].append(seconds(fns[n], device))
    return times, warm


def matmul(device: torch.device, dtype: torch.dtype, n: int = 2048) -> tuple[Callable[[], object], float]:
    """An n x n matmul and its FLOPs: the machine's practical dense peak for `dtype`."""
    a, b = torch.randn(n, n, device=device, dtype=dtype), torch.randn(n, n, device=device, dtype=dtype)
    return (lambda: a @ b), 2.0 * n**3


# ---- accuracy ------------------------------------------------------------------------------------------
def deviation(ref: torch.Tensor, out: torch.Tensor) -> tuple[float, float]:
    """(relative L2 error of the per-frame means, largest per-frame relative error of sigma)."""
    mr, mo = ref.mean(0).double(), out.mean(0).double()
    sr, so = ref.std(0, unbiased=False).double(), out.std(0, unbiased=False).double()
    mean_rel = float((mo - mr).norm() / mr.norm().clamp_min(1e-30))
    sigma_rel = float(((so - sr).abs() / sr.clamp_min(1e-30)).max())
    return mean_rel, sigma_rel


def frames(batch: int, device: torch.device) -> torch.Tensor:
    """Real frames of the built-in world, normalised as the data module does."""
    per_drive = max(1, -(-batch // 3))
    data = SyntheticSource(train_drives=1, val_drives=1, test_drives=1, frames_per_drive=per_drive).render()
    x = torch.from_numpy(np.ascontiguousarray(data["frames"][:batch])).permute(0, 3, 1, 2)
    return x.float().div(127.5).sub(1.0).contiguous().to(device)


def cpu_name() -> str:
    if os.path.exists("/proc/cpuinfo"):
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        if names:
            return f"{names[0]} x{os.cpu_count()}"
    return platform.processor() or platform.machine()


def naive_samples(net: nn.Module, x: torch.Tensor, samples: int) -> torch.Tensor:
    """The textbook MC dropout: a Python loop of T fp32 forwards of the batch (the speed reference)."""
    with torch.no_grad(), mc_dropout(net):
        return torch.stack([net(x).reshape(-1).float() for _ in range(samples)])


def load_net(ckpt: str | None, seed: int, dropout: str) -> nn.Module:
    if ckpt:
        from bayesdrive.models.checkpoints import load_module

        return load_module(ckpt).net.eval()
    torch.manual_seed(seed)
    return SteeringNet(dropout_kind=dropout).eval()


_DTYPES = {"fp32": torch.float32, "bf16": torch.bfloat16, "fp16": torch.float16}


def run(args: argparse.Namespace) -> None:
    device = torch.device(args.device)
    net = load_net(args.ckpt, args.seed, args.dropout).to(device)
    layers = declared_layers(net)
    assert layers is not None, "benchmark expects a network that declares its blocks (mc_layers)"
    hw = tuple(net.input_shape[1:])
    low = "bf16" if device.type == "cpu" or torch.cuda.is_bf16_supported() else "fp16"
    peaks = {"fp32": matmul(device, torch.float32), low: matmul(device, _DTYPES[low])}
    model = torch.cuda.get_device_name(device) if device.type == "cuda" else cpu_name()
    print(
        f"machine: {model}; torch {torch.__version__}; threads {torch.get_num_threads()}; "
        f"loadavg at start {os.getloadavg()}"
    )
    print(
        f"network: {type(net).__name__} {tuple(net.input_shape)}, dropout "
        f"{type(layers[0].noise).__name__ if layers[0].noise else 'none'}; chunk {args.chunk}; "
        f"{args.repeats} interleaved rounds per cell (median); the 2048^2 matmul peak is timed in the same "
        "rounds\n"
    )
    header = (
        f"{'variant':28s} {'T':>4s} {'batch':>5s} {'frames/s':>9s} {'x naive':>8s} {'GFLOP/s':>8s} "
        f"{'% peak':>7s} {'mean rel':>9s} {'sigma rel':>9s}"
    )
    print(header)
    print("-" * len(header))
    results = []
    for samples in args.samples:
        for batch in args.batch:
            results += cell(args, net, layers, hw, peaks, low, samples, batch, device)
    print(f"\nloadavg at end {os.getloadavg()}")
    summary(results)


def cell(
    args: argparse.Namespace,
    net: nn.Module,
    layers: list[Layer],
    hw: tuple[int, int],
    peaks: dict,
    low: str,
    samples: int,
    batch: int,
    device: torch.device,
) -> list[tuple]:
    """One (T, batch) cell: every variant and both matmul peaks timed in interleaved rounds."""
    x = frames(batch, device)
    torch.manual_seed(args.seed + 1)  # one fp32 reference per cell: every variant re-seeds for its masks
    ref = mc_samples(
        net, x, samples, chunk=args.chunk, precision="fp32", channels_last=False, algorithm="batched"
    )
    large = batch * samples > 1000  # long calls: fewer rounds, no warm-up (except to compile)
    fns: dict[str, Callable[[], object]] = {f"peak {k}": fn for k, (fn, _) in peaks.items()}
    convs = [layer for layer in layers if isinstance(layer.op, nn.Conv2d)]
    chosen = [v for v in variants(low, args.compile) if v.algorithm != "factored" or factored_applies(convs)]
    chosen.append(production_variant(net, device))
    for v in chosen:
        if v.algorithm == "naive":
            fns[v.name] = lambda: naive_samples(net, x, samples)
        elif v.production:
            predictor = Predictor(net, mc=SamplerConfig(samples=samples, chunk=args.chunk))
            fns[v.name] = lambda predictor=predictor: predictor.raw(x)
        else:
            kw = dict(
                chunk=args.chunk,
                precision=v.precision,
                channels_last=v.channels_last,
                algorithm=v.algorithm,
                compile=v.compile,
            )
            fns[v.name] = lambda kw=kw: mc_samples(net, x, samples, **kw)
    if large:  # compile variants still need their build outside the timed rounds
        for v in chosen:
            if v.compile:
                fns[v.name]()
    times, warm = interleaved(fns, device, args.large_repeats if large else args.repeats, not large)
    peak_rate = {k: [flops / t for t in times[f"peak {k}"]] for k, (_, flops) in peaks.items()}
    naive = times[chosen[0].name]
    rows = []
    for v in chosen:
        t = times[v.name]
        fps = batch / statistics.median(t)
        speedup = statistics.median(tn / tv for tn, tv in zip(naive, t, strict=True))
        rate = [variant_flops(v, layers, hw, samples) * batch / tv for tv in t]
        gflops = statistics.median(rate) / 1e9
        peak_frac = statistics.median(r / p for r, p in zip(rate, peak_rate[v.precision], strict=True))
        is_ref = v == Variant("batched fp32", "batched")
        acc = "reference" if is_ref else "-"
        sigma_rel = 0.0 if is_ref else float("nan")
        if v.algorithm != "naive" and not is_ref:
            torch.manual_seed(args.seed + 1)
            mean_rel, sigma_rel = deviation(ref, fns[v.name]())
            acc = f"{mean_rel:9.2e} {sigma_rel:9.2e}"
        note = f"  (first call incl. compile {warm[v.name]:.0f} s)" if v.compile and not large else ""
        print(
            f"{v.name:28s} {samples:4d} {batch:5d} {fps:9.2f} {speedup:8.1f} {gflops:8.1f} "
            f"{100 * peak_frac:6.1f}% {acc}{note}",
            flush=True,
        )
        rows.append((v, samples, batch, fps, speedup, sigma_rel))
    peak_text = ", ".join(f"{k} {statistics.median(r) / 1e9:.0f}" for k, r in peak_rate.items())
    print(f"{'':28s} matmul peak in these rounds (GFLOP/s): {peak_text}")
    return rows


def summary(results: list) -> None:
    """The target check: T=50, batch 1: >= 30 frames/s and >= 10x naive with sigma within 2%."""
    ok = [r for r in results if r[1] == 50 and r[2] == 1 and r[0].algorithm != "naive" and r[5] <= 0.02]
    if not ok:
        return
    best = max(ok, key=lambda r: r[3])
    rate = "meets" if best[3] >= 30 else "misses"
    ratio = "meets" if best[4] >= 10 else "misses"
    print(
        f"T=50 batch 1: fastest within 2% sigma is '{best[0].name}' at {best[3]:.1f} frames/s "
        f"({rate} >= 30), {best[4]:.1f}x naive ({ratio} >= 10x)"
    )


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--samples", type=int, nargs="+", default=[10, 50, 100])
    p.add_argument("--batch", type=int, nargs="+", default=[1, 64])
    p.add_argument("--repeats", type=int, default=5, help="interleaved timing rounds per cell (median)")
    p.add_argument("--large-repeats", type=int, default=1, help="rounds where batch * T > 1000")
    p.add_argument("--chunk", type=int, default=512)
    p.add_argument("--compile", action="store_true", help="add torch.compile variants")
    p.add_argument("--ckpt", default=None, help="a trained checkpoint (default: a freshly initialised net)")
    p.add_argument("--dropout", default="spatial", help="dropout kind of the freshly initialised net")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    run(args)


if __name__ == "__main__":
    sys.exit(main())
