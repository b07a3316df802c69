"""Crop (sky and hood rows) and resize to the network input, once per frame before caching.

The cache holds RGB uint8 frames; a YUV network input is converted per item (a 3x3 matrix) so that
colour augmentation still acts on RGB.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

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


def to_color(image: np.ndarray, color: str) -> np.ndarray:
    """An RGB uint8 image (..., 3) in the network's colour space (rgb or yuv), uint8."""
    if color == "rgb":
        return image
    if color == "yuv":
        yuv = image.astype(np.float32) @ _YUV.T.astype(np.float32) + np.array([0, 128, 128], np.float32)
        return np.clip(np.rint(yuv), 0, 255).astype(np.uint8)
    raise ConfigError(f"data.color must be rgb or yuv, got {color!r}")
