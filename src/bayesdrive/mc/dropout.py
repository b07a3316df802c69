"""Dropout family used for MC-dropout sampling.

Every module here draws fresh noise per sample of the batch, so a batch made of T copies of one frame
yields T independent stochastic passes. Noise is applied while the module is in training mode or while
MC sampling is switched on (`mc_dropout`), so the rest of the network can stay in eval mode.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
from torch import nn

from bayesdrive.errors import ConfigError

KINDS = ("element", "spatial", "gaussian", "gaussian_spatial", "none")


class StochasticDropout(nn.Module):
    """Base class: multiplicative noise with mean 1, switched by `training` or `mc_active`.

    `warmup` in [0, 1] scales the drop rate while training (a curriculum: 0 trains without noise); MC
    sampling always uses the full rate.
    """

    per_channel: bool = False

    def __init__(self, keep_prob: float) -> None:
        super().__init__()
        if not 0.0 < keep_prob <= 1.0:
            raise ConfigError(f"dropout.keep_prob must be in (0, 1], got {keep_prob}")
        self.keep_prob = float(keep_prob)
        self.mc_active = False
        self.warmup = 1.0

    def draw(self, shape: torch.Size, like: torch.Tensor, keep: float | None = None) -> torch.Tensor:
        raise NotImplementedError

    def draw_like(self, ref: torch.Tensor) -> torch.Tensor:
        """The noise for activation `ref` from `rand_like`/`randn_like`, which exported graphs can hold
        (ONNX RandomUniformLike) where a fresh tensor's `bernoulli_` has no form; same distribution."""
        raise NotImplementedError

    def _ref(self, ref: torch.Tensor) -> torch.Tensor:
        return ref[:, :, :1, :1] if self.per_channel and ref.dim() == 4 else ref

    def noise_shape(self, x: torch.Tensor) -> torch.Size:
        if self.per_channel and x.dim() > 2:
            return torch.Size((*x.shape[:2], *([1] * (x.dim() - 2))))
        return x.shape

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.mc_active:
            keep = self.keep_prob
        elif self.training:
            keep = 1.0 - (1.0 - self.keep_prob) * self.warmup
        else:
            return x
        return x if keep == 1.0 else x * self.draw(self.noise_shape(x), x, keep)

    def extra_repr(self) -> str:
        return f"keep_prob={self.keep_prob}"


SMALL_MASK = 4096  # elements: below this a mask is drawn with `bernoulli_`


def bernoulli_mask(shape: torch.Size, keep: float, like: torch.Tensor) -> torch.Tensor:
    """Bernoulli(keep) / keep in `like`'s dtype and device.

    Large masks take each element from 16 random bits (kept when u < round(keep * 2^16), so keep is
    honoured to 1.5e-5), four elements per 64-bit draw, and turn the boolean into the dtype through a
    uint8 view. On this project's CPU that is 3-4x faster than 32-bit draws with a bool-to-bf16
    conversion, whose cast and scale took more time than the random numbers; per-element masks dominate
    MC sampling and training with element dropout. Small masks keep `bernoulli_`, whose fewer calls cost
    less (13 against 22 us for a 24-channel mask).
    """
    n = shape.numel()
    if n < SMALL_MASK:
        return torch.empty(shape, dtype=like.dtype, device=like.device).bernoulli_(keep).div_(keep)
    bits = torch.empty((n + 3) // 4, dtype=torch.int64, device=like.device).random_(-(2**63), None)
    last_kept = min(max(round(keep * 2**16) - 2**15 - 1, -(2**15)), 2**15 - 1)  # u as signed int16
    kept = in_layout_of(bits.view(torch.int16)[:n], shape, like) <= last_kept
    return kept.view(torch.uint8).to(like.dtype).div_(keep)


def in_layout_of(flat: torch.Tensor, shape: torch.Size, like: torch.Tensor) -> torch.Tensor:
    """`flat` as a tensor of `shape` laid out in memory like `like` (e.g. channels_last).

    An element-wise product of two layouts falls off the vectorised path: a contiguous mask on a
    channels_last activation made element dropout cost 1.7x a mask in the activation's own layout.
    """
    if like.shape != shape or like.is_contiguous():
        return flat.view(shape)
    order = sorted(range(len(shape)), key=like.stride, reverse=True)  # outermost dimension first
    return flat.view([shape[d] for d in order]).permute([order.index(d) for d in range(len(shape))])


class BernoulliDropout(StochasticDropout):
    """Bernoulli(p) mask with inverted scaling 1/p, so the expected activation is unchanged."""

    def draw(self, shape: torch.Size, like: torch.Tensor, keep: float | None = None) -> torch.Tensor:
        return bernoulli_mask(shape, self.keep_prob if keep is None else keep, like)

    def draw_like(self, ref: torch.Tensor) -> torch.Tensor:
        ref = self._ref(ref)
        return (torch.rand_like(ref) < self.keep_prob).to(ref.dtype) / self.keep_prob


class SpatialBernoulliDropout(BernoulliDropout):
    """One Bernoulli draw per (sample, channel): whole feature maps are kept or dropped."""

    per_channel = True


class GaussianDropout(StochasticDropout):
    """Multiplicative N(1, (1-p)/p) noise: the Gaussian with Bernoulli dropout's mean and variance."""

    def draw(self, shape: torch.Size, like: torch.Tensor, keep: float | None = None) -> torch.Tensor:
        keep = self.keep_prob if keep is None else keep
        std = ((1.0 - keep) / keep) ** 0.5
        return torch.empty(shape, dtype=like.dtype, device=like.device).normal_(1.0, std)

    def draw_like(self, ref: torch.Tensor) -> torch.Tensor:
        std = ((1.0 - self.keep_prob) / self.keep_prob) ** 0.5
        return torch.randn_like(self._ref(ref)) * std + 1.0


class SpatialGaussianDropout(GaussianDropout):
    """Gaussian multiplicative noise shared over each feature map."""

    per_channel = True


def make_dropout(kind: str, keep_prob: float, spatial_input: bool) -> nn.Module:
    """Dropout module for one layer; `spatial_input` is False for FC layers (spatial kinds fall back)."""
    if kind == "none":
        return nn.Identity()
    if kind in ("element",) or (kind == "spatial" and not spatial_input):
        return BernoulliDropout(keep_prob)
    if kind == "spatial":
        return SpatialBernoulliDropout(keep_prob)
    if kind == "gaussian" or (kind == "gaussian_spatial" and not spatial_input):
        return GaussianDropout(keep_prob)
    if kind == "gaussian_spatial":
        return SpatialGaussianDropout(keep_prob)
    raise ConfigError(f"dropout.kind must be one of {', '.join(KINDS)}, got {kind!r}")


def stochastic_layers(model: nn.Module) -> list[StochasticDropout]:
    return [m for m in model.modules() if isinstance(m, StochasticDropout) and m.keep_prob < 1.0]


@contextlib.contextmanager
def mc_dropout(model: nn.Module, active: bool = True) -> Iterator[nn.Module]:
    """Keep dropout sampling on inside the block whatever the model's train/eval mode."""
    layers = stochastic_layers(model)
    previous = [m.mc_active for m in layers]
    for m in layers:
        m.mc_active = active
    try:
        yield model
    finally:
        for m, p in zip(layers, previous, strict=True):
            m.mc_active = p
