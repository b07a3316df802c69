"""The built-in driving world: procedurally drawn front-camera frames with their true road curvature.

Each drive is a road whose curvature k(s) (1/m, + = left) varies smoothly with arc length s: straight
stretches, gentle and sharp curves of both signs, blended by Gaussian smoothing into clothoid-like
transitions. The car sits at a point of the road with a small lateral offset and heading error; a
pinhole camera over a flat ground plane sees the road ahead (edges, lane markings, texture), a horizon
and the sky. The label is the road's curvature at the car.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from bayesdrive.data.cache import cached_arrays
from bayesdrive.data.frames import SPLITS, FrameSet

RENDERER_VERSION = 1
ARC_STEP_M = 0.5


@dataclass(frozen=True)
class Camera:
    height_m: float = 1.4
    hfov_deg: float = 60.0
    horizon: float = 0.22  # horizon row as a fraction of the image height
    supersample: int = 2


def curvature_profile(length_m: float, rng: np.random.Generator) -> np.ndarray:
    """Curvature on an arc-length grid of ARC_STEP_M: mostly straight, few sharp turns, both signs."""
    n = int(length_m / ARC_STEP_M) + 1
    k = np.empty(n)
    i = 0
    while i < n:
        seg = int(rng.uniform(30.0, 150.0) / ARC_STEP_M)
        kind = rng.choice(3, p=[0.5, 0.36, 0.14])
        magnitude = (0.0, rng.uniform(0.002, 0.02), rng.uniform(0.02, 0.08))[kind]
        k[i : i + seg] = magnitude * rng.choice([-1.0, 1.0])
        i += seg
    return gaussian_filter1d(k, sigma=10.0 / ARC_STEP_M, mode="nearest")


def road_lateral(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading (rad) and leftward offset (m) of the centreline along s, small-angle integration."""
    heading = np.cumsum(k) * ARC_STEP_M
    left = np.cumsum(heading) * ARC_STEP_M
    return heading, left


def _ground_rows(h: int, w: int, cam: Camera) -> tuple[np.ndarray, np.ndarray, float, int]:
    focal = (w / 2) / np.tan(np.radians(cam.hfov_deg) / 2)
    horizon = int(round(cam.horizon * h))
    rows = np.arange(horizon + 1, h) + 0.5 - horizon
    distance = focal * cam.height_m / rows
    return distance, (np.arange(w) + 0.5 - w / 2) / focal, focal, horizon


def render_frame(
    heading: np.ndarray,
    left: np.ndarray,
    s0: float,
    size: tuple[int, int],
    rng: np.random.Generator,
    cam: Camera = Camera(),
) -> np.ndarray:
    """One RGB frame (H, W, 3) uint8 of the road seen from arc position s0."""
    ss = cam.supersample
    h, w = size[0] * ss, size[1] * ss
    distance, ray_x, _, horizon = _ground_rows(h, w, cam)
    offset = rng.normal(0.0, 0.25)  # car to the right of the centreline, m
    yaw = rng.normal(0.0, 0.01)  # car heading error, rad (+ = left)
    half_width = rng.uniform(1.7, 3.4)
    s_ahead = s0 + distance
    grid = np.arange(len(left)) * ARC_STEP_M
    road_left = np.interp(s_ahead, grid, left) - np.interp(s0, grid, left)
    road_left -= (np.interp(s0, grid, heading) + yaw) * distance
    centre_x = -offset - road_left  # centreline, m to the right of the car, per row
    x = ray_x[None, :] * distance[:, None]  # ground point of each pixel, m to the right
    dx = np.abs(x - centre_x[:, None])

    light = rng.uniform(0.55, 1.3)
    tint = rng.normal(1.0, 0.05, size=3)
    grass = np.array([70.0, 110.0, 45.0]) * rng.uniform(0.7, 1.2, size=3)
    asphalt = np.array([95.0, 95.0, 100.0]) * rng.uniform(0.75, 1.15)
    line_width = 0.15
    ground = np.where((dx < half_width)[..., None], asphalt, grass)
    edge = (dx > half_width - line_width) & (dx < half_width)
    dashes = (np.mod(s_ahead, 12.0) < 4.0)[:, None] & (dx < line_width / 2)
    ground = np.where((edge | dashes)[..., None], np.array([225.0, 225.0, 215.0]), ground)
    ground = ground * (1.0 + 0.12 * rng.standard_normal((h - horizon - 1, w, 1)))
    haze = (1.0 - np.exp(-distance / 250.0))[:, None, None]
    sky_top, sky_low = np.array([90.0, 140.0, 220.0]), np.array([200.0, 215.0, 235.0])
    ground = ground * (1 - haze) + sky_low * haze

    t = np.linspace(0.0, 1.0, horizon + 1)[:, None, None]
    sky = np.broadcast_to(sky_top * (1 - t) + sky_low * t, (horizon + 1, w, 3))
    image = np.concatenate([sky, ground], axis=0) * light * tint
    image = image.reshape(size[0], ss, size[1], ss, 3).mean(axis=(1, 3))
    image += rng.normal(0.0, 3.0, size=image.shape)
    return np.clip(image, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class SyntheticSource:
    """Drives per split, rendered once for a world seed and cached; frames are `frame_spacing_m` apart."""

    train_drives: int = 20
    val_drives: int = 3
    test_drives: int = 3
    frames_per_drive: int = 100
    frame_spacing_m: float = 2.0
    height: int = 66
    width: int = 200
    seed: int = 0

    def load(self, cache_dir: str) -> FrameSet:
        spec = {"renderer": RENDERER_VERSION} | asdict(self)
        arrays = cached_arrays(cache_dir, "synthetic", spec, self.render)
        return FrameSet(
            frames=arrays["frames"],
            labels=np.asarray(arrays["labels"]),
            split=np.asarray(SPLITS)[arrays["split"]],
            drive=np.asarray(arrays["drive"]),
            time_s=np.asarray(arrays["time_s"]),
        )

    def render(self) -> dict[str, np.ndarray]:
        counts = (self.train_drives, self.val_drives, self.test_drives)
        n = sum(counts) * self.frames_per_drive
        frames = np.empty((n, self.height, self.width, 3), dtype=np.uint8)
        labels = np.empty(n, dtype=np.float32)
        split = np.repeat(np.arange(3), np.asarray(counts) * self.frames_per_drive).astype(np.int8)
        drive = np.repeat(np.arange(sum(counts)), self.frames_per_drive).astype(np.int32)
        time_s = np.tile(np.arange(self.frames_per_drive) * self.frame_spacing_m / 15.0, sum(counts))
        lookahead = 300.0
        for d in range(sum(counts)):
            rng = np.random.default_rng([self.seed, d])
            length = self.frames_per_drive * self.frame_spacing_m + lookahead
            k = curvature_profile(length, rng)
            heading, left = road_lateral(k)
            for j in range(self.frames_per_drive):
                i = d * self.frames_per_drive + j
                s0 = j * self.frame_spacing_m
                labels[i] = k[int(round(s0 / ARC_STEP_M))]
                frames[i] = render_frame(heading, left, s0, (self.height, self.width), rng)
        return {"frames": frames, "labels": labels, "split": split, "drive": drive, "time_s": time_s}
