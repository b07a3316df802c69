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
from bayesdrive.models import SteeringNet
from bayesdrive.sampling import Layer, mc_samples, naive_samples, parse_layers


@dataclass(frozen=True)
class Variant:
    name: str
    method: str  # naive | batched | factored
    precision: str = "fp32"
    channels_last: bool = False
    compile: bool = False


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
    if v.method == "naive":
        return samples * sum(f)
    if v.method == "batched":
        return f[0] + samples * sum(f[1:])
    kh, kw = layers[1].op.kernel_size
    mix = f[1] / (kh * kw)  # the (T x Cin) @ (Cin x H*W*O) mask-weighted sum of the partials
    return f[0] + f[1] + samples * (mix + sum(f[2:]))


# ---- timing --------------------------------------------------------------------------------------------
def timed(fn: Callable[[], object], device: torch.device, repeats: int, warmup: bool = True) -> float:
    """Median seconds of `fn` over `repeats` runs after one warm-up (CUDA events on a GPU)."""
    if warmup:
        fn()
    times = []
    for _ in range(repeats):
        if device.type == "cuda":
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            start.record()
            fn()
            end.record()
            torch.cuda.synchronize()
            times.append(start.elapsed_time(end) / 1e3)
        else:
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def matmul_peak(device: torch.device, dtype: torch.dtype, repeats: int, n: int = 2048) -> float:
    """Achieved GFLOP/s of an n x n matmul: the machine's practical dense peak for `dtype`."""
    a, b = torch.randn(n, n, device=device, dtype=dtype), torch.randn(n, n, device=device, dtype=dtype)
    return 2.0 * n**3 / timed(lambda: a @ b, device, repeats) / 1e9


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


def load_net(ckpt: str | None, seed: int) -> nn.Module:
    if ckpt:
        from bayesdrive.checkpoints import load_module

        return load_module(ckpt).net.eval()
    torch.manual_seed(seed)
    return SteeringNet().eval()


def run(args: argparse.Namespace) -> None:
    device = torch.device(args.device)
    net = load_net(args.ckpt, args.seed).to(device)
    layout = parse_layers(net)
    assert layout is not None, "benchmark expects a SteeringNet"
    layers = layout[0] + layout[1]
    hw = tuple(net.input_shape[1:])
    low = "bf16" if device.type == "cpu" or torch.cuda.is_bf16_supported() else "fp16"
    peaks = {"fp32": matmul_peak(device, torch.float32, args.repeats)}
    peaks[low] = matmul_peak(
        device, getattr(torch, {"bf16": "bfloat16", "fp16": "float16"}[low]), args.repeats
    )
    model = torch.cuda.get_device_name(device) if device.type == "cuda" else cpu_name()
    print(
        f"machine: {model}; torch {torch.__version__}; threads {torch.get_num_threads()}; "
        f"loadavg at start {os.getloadavg()}"
    )
    print(f"matmul peak (2048^2): fp32 {peaks['fp32']:.0f} GFLOP/s, {low} {peaks[low]:.0f} GFLOP/s")
    print(
        f"network: {type(net).__name__} {tuple(net.input_shape)}, dropout "
        f"{type(layers[0].noise).__name__ if layers[0].noise else 'none'}; chunk {args.chunk}; "
        f"median of {args.repeats}\n"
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
            x = frames(batch, device)
            torch.manual_seed(
                args.seed + 1
            )  # one fp32 reference per (T, batch): every variant draws its masks
            ref = mc_samples(net, x, samples, chunk=args.chunk, precision="fp32", method="batched")
            large = batch * samples > 1000  # long calls: fewer repeats, no warm-up (except to compile)
            reps = args.large_repeats if large else args.repeats
            naive_fps = None
            for v in variants(low, args.compile):
                if v.method == "naive":
                    fn = lambda x=x, samples=samples: naive_samples(net, x, samples)  # noqa: E731
                else:
                    kw = dict(
                        chunk=args.chunk,
                        precision=v.precision,
                        channels_last=v.channels_last,
                        method=v.method,
                        compile=v.compile,
                    )
                    fn = lambda kw=kw, x=x, samples=samples: mc_samples(net, x, samples, **kw)  # noqa: E731
                t0 = time.perf_counter()
                seconds = timed(fn, device, reps, warmup=v.compile or not large)
                build = time.perf_counter() - t0 - seconds * (reps + 1)
                fps = batch / seconds
                naive_fps = fps if v.method == "naive" else naive_fps
                gflops = variant_flops(v, layers, hw, samples) * fps / 1e9
                is_ref = v == Variant("batched fp32", "batched")
                mean_rel = sigma_rel = 0.0 if is_ref else float("nan")
                if v.method != "naive" and not (
                    v.method == "batched" and v.precision == "fp32" and not v.channels_last
                ):
                    torch.manual_seed(args.seed + 1)
                    out = fn()
                    mean_rel, sigma_rel = deviation(ref, out)
                acc = "-" if mean_rel != mean_rel else f"{mean_rel:9.2e} {sigma_rel:9.2e}"
                acc = "reference" if is_ref else acc
                note = f"  (first call incl. compile {build:.0f} s)" if v.compile else ""
                print(
                    f"{v.name:28s} {samples:4d} {batch:5d} {fps:9.2f} {fps / naive_fps:8.1f} {gflops:8.1f} "
                    f"{100 * gflops / peaks[v.precision]:6.1f}% {acc}{note}",
                    flush=True,
                )
                results.append((v, samples, batch, fps, fps / naive_fps, sigma_rel))
    print(f"\nloadavg at end {os.getloadavg()}")
    summary(results)


def summary(results: list) -> None:
    """The target check: T=50, batch 1: >= 30 frames/s and >= 10x naive with sigma within 2%."""
    ok = [r for r in results if r[1] == 50 and r[2] == 1 and r[0].method != "naive" and r[5] <= 0.02]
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
    p.add_argument("--repeats", type=int, default=5, help="timed runs per cell (median)")
    p.add_argument("--large-repeats", type=int, default=1, help="timed runs where batch * T > 1000")
    p.add_argument("--chunk", type=int, default=512)
    p.add_argument("--compile", action="store_true", help="add torch.compile variants")
    p.add_argument("--ckpt", default=None, help="a trained checkpoint (default: a freshly initialised net)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    run(args)


if __name__ == "__main__":
    sys.exit(main())
