"""Crop (sky and hood rows) and resize to the network input, once per frame before caching; and the
batch conversion of cached frames to the network's input (`frame_batch`), shared by every data format.

The cache holds RGB uint8 frames; a YUV network input is converted per batch (a 3x3 matrix) after
augmentation, so that colour augmentation still acts on RGB.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import torch
from PIL import Image

from bayesdrive.data.augment import Augment
from bayesdrive.errors import ConfigError, check

# BT.601 full-range RGB -> YUV (U, V offset by 128 so they fit uint8).
_YUV = np.array([[0.299, 0.587, 0.114], [-0.168736, -0.331264, 0.5], [0.5, -0.418688, -0.081312]])


class BadFrame(ValueError):
    """A frame that cannot be used (missing, undecodable, too small); the message says why."""


@dataclass(frozen=True)
class Preprocess:
    """Rows cut from the top (sky) and bottom (hood), then a resize to height x width."""

    crop_top: int = 0
    crop_bottom: int = 0
    height: int = 66
    width: int = 200

    def __post_init__(self) -> None:
        for key in ("crop_top", "crop_bottom"):
            check(getattr(self, key) >= 0, f"data.source.preprocess.{key}", ">= 0", getattr(self, key))

    def __call__(self, image: np.ndarray) -> np.ndarray:
        h, w = image.shape[:2]
        if image.ndim != 3 or image.shape[2] != 3:
            raise BadFrame(f"image has shape {image.shape}, expected H x W x 3")
        if h <= self.crop_top + self.crop_bottom:
            raise BadFrame(
                f"{w}x{h} pixels, smaller than the crop (top {self.crop_top} + bottom "
                f"{self.crop_bottom} rows)"
            )
        cropped = image[self.crop_top : h - self.crop_bottom]
        if cropped.shape[:2] == (self.height, self.width):
            return np.ascontiguousarray(cropped, dtype=np.uint8)
        resized = Image.fromarray(cropped).resize(
            (self.width, self.height), Image.BILINEAR, reducing_gap=None
        )
        return np.asarray(resized, dtype=np.uint8)

    def draft_scale(self, size: tuple[int, int]) -> int:
        """The largest JPEG reduction 1/s (s = 8, 4, 2) whose frame, cropped, still covers the network
        input on both axes, with the image and crop on whole reduced pixels; 1 where none does."""
        w, h = size
        for s in (8, 4, 2):
            whole = all(v % s == 0 for v in (w, h, self.crop_top, self.crop_bottom))
            kept = (h - self.crop_top - self.crop_bottom) // s
            if whole and w // s >= self.width and kept >= self.height:
                return s
        return 1

    def reduced(self, s: int) -> Preprocess:
        """The same crop for a frame decoded at 1/s of its size."""
        return replace(self, crop_top=self.crop_top // s, crop_bottom=self.crop_bottom // s)


def to_color(image: np.ndarray, color: str) -> np.ndarray:
    """An RGB uint8 image (..., 3) in the network's colour space (rgb or yuv), uint8."""
    if color == "rgb":
        return image
    if color == "yuv":
        yuv = image.astype(np.float32) @ _YUV.T.astype(np.float32) + np.array([0, 128, 128], np.float32)
        return np.clip(np.rint(yuv), 0, 255).astype(np.uint8)
    raise ConfigError(f"data.color must be rgb or yuv, got {color!r}")


class FrameBatch(NamedTuple):
    images: torch.Tensor  # (B, 3, H, W) float32 in [-1, 1]
    labels: torch.Tensor  # (B,) float32
    index: torch.Tensor  # (B,) int64, global frame index


def frame_batch(
    images: np.ndarray,
    labels: np.ndarray,
    index: np.ndarray,
    epochs: Sequence[int | None],
    augment: Augment | None,
    seed: int,
    color: str,
) -> FrameBatch:
    """uint8 frames (B, H, W, 3) of global `index` as the network's batch: the one conversion of every
    data format. A frame is augmented where its epoch is not None, keyed by (seed, epoch, index)."""
    images, labels = images.copy(), labels.astype(np.float32)
    if augment is not None:
        for k, (j, epoch) in enumerate(zip(index, epochs, strict=True)):
            if epoch is not None:
                images[k], labels[k] = augment(images[k], float(labels[k]), augment.rng(seed, epoch, int(j)))
    tensor = torch.from_numpy(to_color(images, color)).permute(0, 3, 1, 2)
    tensor = tensor.float().div_(127.5).sub_(1.0)
    return FrameBatch(tensor, torch.from_numpy(labels), torch.from_numpy(np.asarray(index, np.int64)))
