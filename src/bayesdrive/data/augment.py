"""Training-only augmentation, drawn from (seed, epoch, frame index) so any worker gives the same frame.

A horizontal flip mirrors the road and negates the curvature; a lateral shift of `dx` pixels moves the
camera sideways and adds `-dx * shift_curvature_per_px` to the label (content moving right means the car
sits left of its path and must steer right to return).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bayesdrive.seeding import derived_seed


@dataclass(frozen=True)
class Augment:
    flip_p: float = 0.5
    brightness: float = 0.2  # factor drawn from 1 +- brightness
    contrast: float = 0.2
    hue: float = 0.03  # channel-mixing amplitude: a small rotation of the colour wheel
    shadow_p: float = 0.3
    shift_px: int = 0  # max lateral shift; 0 turns it off
    shift_curvature_per_px: float = 0.0005

    def rng(self, seed: int, epoch: int, index: int) -> np.random.Generator:
        return np.random.default_rng(derived_seed(seed, "augment", epoch, index))

    def __call__(self, image: np.ndarray, label: float, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Augmented copy of an (H, W, 3) uint8 RGB image and its curvature label."""
        x = image.astype(np.float32)
        if self.shift_px > 0:
            dx = int(rng.integers(-self.shift_px, self.shift_px + 1))
            x = shift_columns(x, dx)
            label -= dx * self.shift_curvature_per_px
        if rng.random() < self.flip_p:
            x, label = x[:, ::-1], -label
        if self.brightness or self.contrast:
            b = 1.0 + rng.uniform(-self.brightness, self.brightness)
            c = 1.0 + rng.uniform(-self.contrast, self.contrast)
            mean = x.mean()
            x = (x - mean) * c + mean * b
        if self.hue:
            x = x @ (
                np.eye(3, dtype=np.float32) + rng.uniform(-self.hue, self.hue, (3, 3)).astype(np.float32)
            )
        if rng.random() < self.shadow_p:
            x = random_shadow(x, rng)
        return np.clip(x, 0, 255).astype(np.uint8), float(label)


def shift_columns(x: np.ndarray, dx: int) -> np.ndarray:
    """Content moved `dx` columns to the right, edge columns repeated."""
    if dx == 0:
        return x
    cols = np.clip(np.arange(x.shape[1]) - dx, 0, x.shape[1] - 1)
    return x[:, cols]


def random_shadow(
    x: np.ndarray, rng: np.random.Generator, strength: tuple[float, float] = (0.4, 0.8)
) -> np.ndarray:
    """Darken the part of the frame on one side of a random line from the top edge to the bottom edge."""
    h, w = x.shape[:2]
    top, bottom = rng.uniform(0, w, size=2)
    cols = top + (bottom - top) * (np.arange(h)[:, None] / max(h - 1, 1))
    mask = (np.arange(w)[None, :] < cols) if rng.random() < 0.5 else (np.arange(w)[None, :] >= cols)
    return np.where(mask[..., None], x * rng.uniform(*strength), x)
