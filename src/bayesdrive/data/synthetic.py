"""The built-in driving world: procedurally drawn front-camera frames with their true road curvature.

Each drive is a road whose curvature k(s) (1/m, + = left) varies smoothly with arc length s: straight
stretches, gentle and sharp curves of both signs, blended by Gaussian smoothing into clothoid-like
transitions. The car sits at a point of the road with a small lateral offset and heading error; a
pinhole camera over a flat ground plane sees the road ahead (edges, lane markings, texture), a horizon
and the sky. The label is the road's curvature at the car.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from bayesdrive.data.cache import cached_arrays
from bayesdrive.data.conditions import (
    TAG_KEYS,
    Conditions,
    cast_shadows,
    draw_conditions,
    light_scene,
    paint_road,
    place_vehicle,
    rain,
    weather_haze,
)
from bayesdrive.data.corruptions import CorruptionConfig, as_corruption, drive_clock
from bayesdrive.data.frames import SPLITS, FrameSet

RENDERER_VERSION = 2  # bump when rendering changes: caches rebuild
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
    offset: float | None = None,
    yaw: float | None = None,
    half_width: float | None = None,
    conditions: Conditions | None = None,
) -> np.ndarray:
    """One RGB frame (H, W, 3) uint8 of the road seen from arc position s0.

    `offset` (m, car to the right of the centreline), `yaw` (rad, + = left) and `half_width` (m) pin
    the car's pose and the road; left None they are drawn from `rng`, as for the training frames.
    `conditions` (road type, time of day, weather, shadows, a vehicle ahead) default to the plain world:
    a marked rural road on a clear day.
    """
    ss = cam.supersample
    h, w = size[0] * ss, size[1] * ss
    distance, ray_x, focal, horizon = _ground_rows(h, w, cam)
    offset = rng.normal(0.0, 0.25) if offset is None else offset  # car right of the centreline, m
    yaw = rng.normal(0.0, 0.01) if yaw is None else yaw  # car heading error, rad (+ = left)
    half_width = rng.uniform(1.7, 3.4) if half_width is None else half_width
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
    cond = conditions or Conditions()
    # The plain world draws nothing more from rng, so it renders as before conditions existed.
    xr = rng if cond.plain else np.random.default_rng(rng.integers(2**63))
    ground = paint_road(dx, s_ahead, half_width, asphalt, grass, cond.road, xr)
    depth = np.broadcast_to(distance[:, None], dx.shape).copy()
    if cond.shadows and cond.time != "night":
        ground = cast_shadows(ground, x - centre_x[:, None], s_ahead, xr)
    if cond.vehicle_ahead:
        place_vehicle(ground, depth, distance, centre_x, focal, cond.time == "night", xr)
    ground = ground * (1.0 + 0.12 * rng.standard_normal((h - horizon - 1, w, 1)))
    sky_top, sky_low = np.array([90.0, 140.0, 220.0]), np.array([200.0, 215.0, 235.0])
    t = np.linspace(0.0, 1.0, horizon + 1)[:, None, None]
    sky = np.broadcast_to(sky_top * (1 - t) + sky_low * t, (horizon + 1, w, 3))
    if cond.plain:
        haze = (1.0 - np.exp(-distance / 250.0))[:, None, None]
        ground = ground * (1 - haze) + sky_low * haze
    else:
        sky, ground = light_scene(sky, ground, x, depth, cond.time, xr)
        haze, haze_colour = weather_haze(depth, cond.weather, xr)
        dim = {"day": 1.0, "dusk": 0.6, "night": 0.08}[cond.time]
        ground = ground * (1 - haze[..., None]) + haze_colour * dim * haze[..., None]
        if cond.weather == "fog":
            sky = np.broadcast_to(haze_colour * dim, sky.shape)
        if cond.time == "night":
            light = light**0.25

    image = np.concatenate([sky, ground], axis=0) * light * tint
    if cond.weather == "rain":
        image = rain(image, xr)
    image = image.reshape(size[0], ss, size[1], ss, 3).mean(axis=(1, 3))
    image += rng.normal(0.0, 3.0, size=image.shape)
    return np.clip(image, 0, 255).astype(np.uint8)


DEFAULT_MIX: dict[str, Any] = {
    "road": {"rural": 0.6, "highway": 0.25, "unmarked": 0.15},
    "time": {"day": 0.8, "dusk": 0.12, "night": 0.08},
    "weather": {"clear": 0.8, "rain": 0.1, "fog": 0.1},
    "shadows": 0.2,
    "vehicle_ahead": 0.15,
}


@dataclass(frozen=True)
class SyntheticSource:
    """Drives per split, rendered once for a world seed and cached; frames are `frame_spacing_m` apart.

    Every frame draws its own conditions from the `conditions` mix (see `draw_conditions`; None, the
    default: the plain world, rural road on a clear day) and its camera height and pitch from
    `camera_jitter` {height_m, pitch_deg} (standard deviations); its condition tags come with the FrameSet.
    A `corruption` (bayesdrive.data.corruptions) acts on the rendered frames at their stored size, each
    frame's identity `synthetic/<world seed>/<index>`; they are cached beside the clean ones.
    """

    train_drives: int = 20
    val_drives: int = 3
    test_drives: int = 3
    frames_per_drive: int = 100
    frame_spacing_m: float = 2.0
    height: int = 66
    width: int = 200
    seed: int = 0
    conditions: Mapping[str, Any] | None = None  # e.g. DEFAULT_MIX; None: the plain world
    camera_jitter: Mapping[str, float] | None = None  # e.g. {"height_m": 0.05, "pitch_deg": 0.5}
    corruption: CorruptionConfig | Mapping[str, Any] | None = None  # null: the frames as rendered

    def load(self, cache_dir: str) -> FrameSet:
        world = {k: v for k, v in asdict(self).items() if k != "corruption"}  # the clean frames' key
        spec = {"renderer": RENDERER_VERSION} | world
        arrays = cached_arrays(cache_dir, "synthetic", spec, self.render)
        return FrameSet(
            images=self._corrupted(cache_dir, spec, arrays),
            labels=np.asarray(arrays["labels"]),
            split=np.asarray(SPLITS)[arrays["split"]],
            drive=np.asarray(arrays["drive"]),
            time_s=np.asarray(arrays["time_s"]),
            tags={k: np.asarray(arrays[f"tag_{k}"]) for k in TAG_KEYS if f"tag_{k}" in arrays},
        )

    def _corrupted(self, cache_dir: str, spec: dict[str, Any], arrays: dict[str, np.ndarray]) -> np.ndarray:
        """The rendered frames under `corruption` (cached as their own entry), or as rendered."""
        c = as_corruption(self.corruption)
        if c is None:
            return arrays["frames"]

        def build() -> dict[str, np.ndarray]:
            split = None if c.splits is None else np.asarray(SPLITS)[arrays["split"]]
            frames = np.array(arrays["frames"])
            clock = drive_clock(arrays["drive"], arrays["time_s"], split, c.splits)
            for i in range(len(frames)):
                frames[i] = c.apply(frames[i], f"synthetic/{self.seed}/{i}", float(clock[i]))
            return {"frames": frames}

        return cached_arrays(cache_dir, "synthetic", spec | {"corruption": c.spec()}, build)["frames"]

    def _camera(self, rng: np.random.Generator) -> Camera:
        jitter = dict(self.camera_jitter or {})
        base = Camera()
        focal_rows = (self.width / 2) / np.tan(np.radians(base.hfov_deg) / 2) / self.height
        pitch = np.radians(rng.normal(0.0, float(jitter.get("pitch_deg", 0.0))))  # + = nose down
        return Camera(
            height_m=base.height_m + rng.normal(0.0, float(jitter.get("height_m", 0.0))),
            horizon=base.horizon - float(np.tan(pitch)) * focal_rows,
        )

    def render(self) -> dict[str, np.ndarray]:
        counts = (self.train_drives, self.val_drives, self.test_drives)
        n = sum(counts) * self.frames_per_drive
        frames = np.empty((n, self.height, self.width, 3), dtype=np.uint8)
        labels = np.empty(n, dtype=np.float32)
        split = np.repeat(np.arange(3), np.asarray(counts) * self.frames_per_drive).astype(np.int8)
        drive = np.repeat(np.arange(sum(counts)), self.frames_per_drive).astype(np.int32)
        time_s = np.tile(np.arange(self.frames_per_drive) * self.frame_spacing_m / 15.0, sum(counts))
        tags = {k: np.empty(n, dtype="<U16") for k in TAG_KEYS}
        lookahead = 300.0
        for d in range(sum(counts)):
            rng = np.random.default_rng([self.seed, d])
            look = np.random.default_rng([self.seed, d, 0xC0])  # conditions and camera: their own stream
            length = self.frames_per_drive * self.frame_spacing_m + lookahead
            k = curvature_profile(length, rng)
            heading, left = road_lateral(k)
            for j in range(self.frames_per_drive):
                i = d * self.frames_per_drive + j
                s0 = j * self.frame_spacing_m
                cond = draw_conditions(self.conditions, look) if self.conditions else Conditions()
                cam = self._camera(look) if self.camera_jitter else Camera()
                labels[i] = k[int(round(s0 / ARC_STEP_M))]
                size = (self.height, self.width)
                frames[i] = render_frame(heading, left, s0, size, rng, cam, conditions=cond)
                for key, value in cond.tags().items():
                    tags[key][i] = value
        return {"frames": frames, "labels": labels, "split": split, "drive": drive, "time_s": time_s} | {
            f"tag_{k}": v for k, v in tags.items()
        }
