"""Image corruptions of a log's frames, as a camera would see them: the `corruption` group (docs/DATA.md).

Each family is a pure function of (uint8 RGB H x W x 3 image, severity 1..5, per-frame seed) to a uint8
RGB image of the same shape. The per-frame seed derives from (`corruption.seed`, the frame's ref), so a
corrupted frame set is the same whatever the worker count, chunking or order. Labels are never touched.

- ImageNet-C (`imagecorruptions`, Hendrycks & Dietterich 2019): its 15 corruptions and 4 extra ones at
  their own severities. They draw from numpy's global random state, which is seeded per call and restored
  after, so the caller's state is left as it was. `glass_blur` costs seconds a frame (docs/DATA.md).
- Weather (albumentations, `weather_*`): fog, rain, snow, sun flare, shadow, their strength parameters
  rising with severity (`WEATHER`); each transform has its own seeded generator.
- `darken`: the exposure lowered by 1, 2, 3, 5, 7 stops (the light halved per stop, in linear light
  through the sRGB curve, then 8-bit again): a camera at dusk and at night without gain.
- `gamma`: v -> v^g with g 1.5, 2, 2.5, 3, 4 (v in [0, 1]): shadows crushed, highlights kept, night-like.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bayesdrive.data.frames import SPLITS
from bayesdrive.errors import ConfigError, check
from bayesdrive.seeding import derived_seed

Family = Callable[[np.ndarray, int, int], np.ndarray]  # (image, severity, seed) -> image
SEVERITIES = (1, 2, 3, 4, 5)
NONE = "none"

IMAGENET_C = (  # imagecorruptions.get_corruption_names("all"): the 15 of ImageNet-C, then its 4 extra
    "gaussian_noise",
    "shot_noise",
    "impulse_noise",
    "defocus_blur",
    "glass_blur",
    "motion_blur",
    "zoom_blur",
    "snow",
    "frost",
    "fog",
    "brightness",
    "contrast",
    "elastic_transform",
    "pixelate",
    "jpeg_compression",
    "speckle_noise",
    "gaussian_blur",
    "spatter",
    "saturate",
)
_OWN_SEED = ("glass_blur", "impulse_noise")  # these two take a seed argument instead of the global state

DARKEN_STOPS = (1.0, 2.0, 3.0, 5.0, 7.0)  # exposure below the recorded one, per severity
GAMMAS = (1.5, 2.0, 2.5, 3.0, 4.0)


def _weather_params(severity: int, shape: tuple[int, ...]) -> dict[str, tuple[str, dict[str, Any]]]:
    """Each weather family's albumentations transform and its parameters at `severity` (1..5)."""
    i = severity - 1
    width = shape[1]
    return {
        "weather_fog": ("RandomFog", {"fog_coef_range": ((0.2, 0.35, 0.5, 0.65, 0.8)[i],) * 2}),
        "weather_rain": (
            "RandomRain",
            {
                "rain_type": ("drizzle", "default", "heavy", "torrential", "torrential")[i],
                "brightness_coefficient": (0.9, 0.8, 0.7, 0.6, 0.5)[i],
                "blur_value": (3, 3, 5, 5, 7)[i],
            },
        ),
        "weather_snow": (
            "RandomSnow",
            {"method": "texture", "snow_point_range": ((0.1, 0.2, 0.3, 0.4, 0.5)[i],) * 2},
        ),
        "weather_sun_flare": (
            "RandomSunFlare",
            {
                "src_radius": max(1, int(width * (0.15, 0.25, 0.35, 0.5, 0.65)[i])),
                "num_flare_circles_range": ((2, 4, 6, 8, 10)[i],) * 2,
            },
        ),
        "weather_shadow": (
            "RandomShadow",
            {
                "num_shadows_limit": ((1, 1), (1, 2), (2, 2), (2, 3), (3, 3))[i],
                "shadow_intensity_range": ((0.3, 0.4, 0.5, 0.6, 0.7)[i],) * 2,
            },
        ),
    }


WEATHER = tuple(_weather_params(1, (1, 1, 3)))


@contextlib.contextmanager
def _numpy_global_seed(seed: int) -> Iterator[None]:
    """numpy's global random state seeded for the block, then put back as it was."""
    state = np.random.get_state()
    np.random.seed(seed % 2**32)
    try:
        yield
    finally:
        np.random.set_state(state)


def _imagenet_c(name: str) -> Family:
    def apply(image: np.ndarray, severity: int, seed: int) -> np.ndarray:
        from imagecorruptions import corrupt

        kwargs = {"seed": seed % 2**32} if name in _OWN_SEED else {}
        with _numpy_global_seed(seed):
            return corrupt(image, severity=severity, corruption_name=name, **kwargs)

    return apply


def _weather(name: str) -> Family:
    def apply(image: np.ndarray, severity: int, seed: int) -> np.ndarray:
        os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")  # no version check over the network
        import albumentations

        kind, params = _weather_params(severity, image.shape)[name]
        transform = getattr(albumentations, kind)(p=1.0, **params)
        transform.set_random_seed(seed)
        return transform(image=image)["image"]

    return apply


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _linear_to_srgb(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.0031308, v * 12.92, 1.055 * np.power(v, 1 / 2.4) - 0.055)


def _to_uint8(v: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(v * 255.0), 0, 255).astype(np.uint8)


def darken(image: np.ndarray, severity: int, seed: int = 0) -> np.ndarray:
    """The exposure `DARKEN_STOPS[severity - 1]` stops lower: linear light times 2^-stops."""
    linear = _srgb_to_linear(image.astype(np.float64) / 255.0)
    return _to_uint8(_linear_to_srgb(linear * 2.0 ** -DARKEN_STOPS[severity - 1]))


def gamma(image: np.ndarray, severity: int, seed: int = 0) -> np.ndarray:
    """v^g, g = `GAMMAS[severity - 1]`: black and white stay, every level between them darkens."""
    return _to_uint8((image.astype(np.float64) / 255.0) ** GAMMAS[severity - 1])


FAMILIES: dict[str, Family] = (
    {name: _imagenet_c(name) for name in IMAGENET_C}
    | {name: _weather(name) for name in WEATHER}
    | {"darken": darken, "gamma": gamma}
)
NAMES = (NONE, *FAMILIES)
# families that draw nothing from their seed: the same frame, severity and family give one image
DETERMINISTIC = (
    *("defocus_blur", "zoom_blur", "brightness", "contrast", "pixelate", "jpeg_compression"),
    *("gaussian_blur", "saturate", "darken", "gamma"),
)


def corrupt(image: np.ndarray, name: str, severity: int, seed: int) -> np.ndarray:
    """`image` (uint8 RGB H x W x 3) under corruption `name` at `severity`, drawn from `seed`."""
    out = np.asarray(FAMILIES[name](np.ascontiguousarray(image), severity, seed))
    if out.shape != image.shape:
        raise ValueError(f"corruption {name} gave a {out.shape} image for a {image.shape} one")
    return out.astype(np.uint8, copy=False)


@dataclass
class CorruptionConfig:
    """The `corruption` group: a family (`none`: every frame as recorded), its severity, the seed of its
    random draws, a window [start_s, end_s) of each drive's own clock (null: every frame) and the splits
    whose frames it corrupts (null: every split; evaluate.py sets the evaluated one, so only those frames
    pay for it)."""

    name: str = NONE
    severity: int = 3
    seed: int = 0
    start_s: float | None = None
    end_s: float | None = None
    splits: list[str] | None = None

    def __post_init__(self) -> None:
        check(self.name in NAMES, "corruption.name", f"one of {', '.join(NAMES)}", self.name)
        check(self.severity in SEVERITIES, "corruption.severity", "an integer in 1..5", self.severity)
        check(self.seed >= 0, "corruption.seed", ">= 0", self.seed)
        start, end = self.start_s, self.end_s
        if start is not None and end is not None and not start < end:
            raise ConfigError(f"corruption.end_s must be > corruption.start_s ({start}), got {end!r}")
        if self.splits is not None:
            self.splits = [str(s) for s in self.splits]
            for split in self.splits:
                check(split in SPLITS, "corruption.splits", f"a list of {', '.join(SPLITS)}", split)

    @property
    def enabled(self) -> bool:
        return self.name != NONE

    def spec(self) -> dict[str, Any]:
        """What a cache key holds of it."""
        return asdict(self)

    def inside(self, time_s: np.ndarray) -> np.ndarray:
        """Per frame time: whether the window holds it."""
        t = np.asarray(time_s, dtype=np.float64)
        lo = -np.inf if self.start_s is None else self.start_s
        hi = np.inf if self.end_s is None else self.end_s
        return (t >= lo) & (t < hi)

    def apply(self, image: np.ndarray, ref: str, time_s: float) -> np.ndarray:
        """The frame `ref` at `time_s` as this corruption shows it (as recorded outside the window)."""
        if not self.enabled or not self.inside(np.asarray(time_s)):
            return image
        return corrupt(image, self.name, self.severity, derived_seed(self.seed, "corruption", ref))


def drive_clock(drive: np.ndarray, time_s: np.ndarray, split: np.ndarray | None = None,
                splits: list[str] | None = None) -> np.ndarray:  # fmt: skip
    """Seconds since each frame's drive began (its first frame): the clock a window is read on; NaN (in
    no window) for frames outside `splits` where `split` names each frame's."""
    drive, t = np.asarray(drive), np.asarray(time_s, dtype=np.float64)
    out = np.empty_like(t)
    for d in np.unique(drive):
        mask = drive == d
        out[mask] = t[mask] - t[mask].min()
    if splits is not None and split is not None:
        out[~np.isin(split, splits)] = np.nan
    return out


def as_corruption(value: CorruptionConfig | Mapping[str, Any] | None) -> CorruptionConfig | None:
    """A source's `corruption` argument (a config node, a dict or None) as a checked config; None where
    it corrupts nothing, so sources without one keep their cache keys."""
    if value is None:
        return None
    c = value if isinstance(value, CorruptionConfig) else CorruptionConfig(**dict(value))
    return c if c.enabled else None


def with_corruption(data: dict[str, Any], corruption: Mapping[str, Any] | None) -> dict[str, Any]:
    """A data config whose source corrupts its frames with `corruption`; `data` itself where it is none,
    so a clean data config (and every key built from it) stays as it was."""
    c = as_corruption(corruption)
    if c is None:
        return data
    return data | {"source": dict(data["source"]) | {"corruption": c.spec()}}
