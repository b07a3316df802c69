"""MC-dropout sampling: T stochastic passes from one batched forward.

The input batch is repeated T times, so each copy gets its own dropout masks; copies are pushed
through in chunks of at most `chunk` frames to bound memory. The first convolution (and its ReLU)
is deterministic, so it runs once per frame and its output is repeated.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import minimize_scalar
from torch import nn

from bayesdrive.dropout import mc_dropout


@dataclass(frozen=True)
class Predictive:
    """Predictive moments per frame; `var` is the population variance over the T samples."""

    mean: torch.Tensor
    var: torch.Tensor
    samples: torch.Tensor  # (T, B)


def resolve_precision(precision: str, device: torch.device) -> torch.dtype | None:
    """`auto` picks bf16 where the hardware runs it fast (CUDA, or CPUs with bf16 units), else fp32."""
    if precision == "fp32":
        return None
    if precision == "bf16":
        return torch.bfloat16
    if precision == "fp16":
        return torch.float16
    if precision != "auto":
        raise ValueError(f"mc.precision must be auto, fp32, bf16 or fp16, got {precision!r}")
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    if device.type == "cpu" and torch.backends.mkldnn.is_available():
        with contextlib.suppress(Exception):
            if torch.ops.mkldnn._is_mkldnn_bf16_supported():
                return torch.bfloat16
    return None


def _deterministic_prefix(net: nn.Module) -> tuple[nn.Module, nn.Module] | None:
    """Split a SteeringNet's features into (conv1+ReLU, rest) when both exist."""
    features = getattr(net, "features", None)
    if not isinstance(features, nn.Sequential) or len(features) < 3:
        return None
    return features[:2], features[2:]


@torch.no_grad()
def mc_samples(
    net: nn.Module,
    x: torch.Tensor,
    samples: int,
    chunk: int = 512,
    precision: str = "fp32",
    channels_last: bool = False,
) -> torch.Tensor:
    """T stochastic outputs per frame, shape (T, B), float32; dropout active, the net otherwise as it is."""
    if samples < 1:
        raise ValueError(f"mc.samples must be >= 1, got {samples}")
    dtype = resolve_precision(precision, x.device)
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    autocast = (
        torch.autocast(device_type=x.device.type, dtype=dtype) if dtype else contextlib.nullcontext()
    )
    batch = x.shape[0]
    per_chunk = max(1, chunk // batch)  # MC copies per forward
    split = _deterministic_prefix(net)
    outputs = []
    with mc_dropout(net), autocast:
        first = split[0](x) if split else x
        for start in range(0, samples, per_chunk):
            copies = min(per_chunk, samples - start)
            rep = first.repeat(copies, *([1] * (first.dim() - 1)))
            if split:
                out = net.head(split[1](rep)).squeeze(-1)
            else:
                out = net(rep)
            outputs.append(out.float().view(copies, batch))
    return torch.cat(outputs, dim=0)


def moments(samples: torch.Tensor, tau_inv: float = 0.0) -> Predictive:
    """Mean and population variance (1/T) over dim 0, plus a homoscedastic noise term `tau_inv`."""
    mean = samples.mean(dim=0)
    var = samples.var(dim=0, unbiased=False) + tau_inv
    return Predictive(mean=mean, var=var, samples=samples)


def gaussian_nll(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    return float(np.mean(0.5 * (np.log(2 * math.pi * var) + (target - mean) ** 2 / var)))


def fit_tau_inv(target: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    """Homoscedastic noise variance that minimises validation NLL (1-D bounded search in log space)."""
    target, mean, var = (np.asarray(a, dtype=np.float64) for a in (target, mean, var))
    scale = float(np.mean((target - mean) ** 2)) + 1e-12
    lo, hi = math.log(scale * 1e-6), math.log(scale * 10.0)
    result = minimize_scalar(
        lambda log_t: gaussian_nll(target, mean, var + math.exp(log_t)),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-4},
    )
    return float(math.exp(result.x))
