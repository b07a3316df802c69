"""Driving conditions of the built-in world: road type, time of day, weather, shadows, a vehicle ahead.

Each effect acts on the supersampled ground plane or image inside `render_frame`, with its own random
stream, so the default condition (rural, day, clear, nothing else) renders exactly as before they existed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter

from bayesdrive.errors import ConfigError, check

ROADS = ("rural", "highway", "unmarked")
TIMES = ("day", "dusk", "night")
WEATHERS = ("clear", "rain", "fog")
PLAIN_TAGS = ("rural", "day", "clear", "no_shadows", "open_road")  # tag values a name leaves out
WHITE = np.array([225.0, 225.0, 215.0])
LINE_WIDTH_M = 0.15


@dataclass(frozen=True)
class Conditions:
    road: str = "rural"  # marked two-lane rural road; highway: three lanes; unmarked: no paint, soft edges
    time: str = "day"
    weather: str = "clear"
    shadows: bool = False
    vehicle_ahead: bool = False

    def __post_init__(self) -> None:
        for key, allowed in (("road", ROADS), ("time", TIMES), ("weather", WEATHERS)):
            value = getattr(self, key)
            check(value in allowed, f"data.source.conditions.{key}", f"one of {', '.join(allowed)}", value)

    @property
    def plain(self) -> bool:
        return self == Conditions()

    def tags(self) -> dict[str, str]:
        """Condition tags of a frame; every value is unique across tags, so it names a metric alone."""
        return {
            "road": self.road,
            "time": self.time,
            "weather": self.weather,
            "shadows": "shadows" if self.shadows else "no_shadows",
            "traffic": "vehicle_ahead" if self.vehicle_ahead else "open_road",
        }


TAG_KEYS = tuple(Conditions().tags())


# ---- condition names: one encoding for schedules, recorded tags and the renderer ----------------------
def condition_names(tags: dict[str, np.ndarray], n: int) -> list[str]:
    """Per frame, its condition tags as a name of the closed-loop schedule (`night+fog`, `clear`)."""
    plain = {*PLAIN_TAGS, ""}
    keys = [k for k in ("road", "time", "weather", "shadows", "traffic") if k in tags]
    return [
        "+".join(str(tags[k][i]) for k in keys if str(tags[k][i]) not in plain) or "clear" for i in range(n)
    ]


def parse_condition(name: str) -> Conditions:
    """A condition name as the renderer's Conditions: `clear`, or `+`-joined values such as `night`,
    `fog`, `dusk+rain`, `highway+night`, `shadows`, `vehicle_ahead` (road, time, weather, extras)."""
    fields: dict[str, object] = {}
    for token in str(name).split("+"):
        if token in ROADS:
            fields["road"] = token
        elif token in TIMES:
            fields["time"] = token
        elif token in WEATHERS:
            fields["weather"] = token
        elif token in ("shadows", "vehicle_ahead"):
            fields[token] = True
        else:
            raise ConfigError(
                f"sim.conditions names {name!r}: {token!r} is none of "
                f"{', '.join(ROADS + TIMES + WEATHERS)}, shadows, vehicle_ahead"
            )
    return Conditions(**fields)  # type: ignore[arg-type]


def draw_conditions(mix: Mapping[str, object], rng: np.random.Generator) -> Conditions:
    """One frame's conditions from a mix {road: {rural: p, ...}, time: {...}, weather: {...},
    shadows: p, vehicle_ahead: p}; a missing entry means the plain condition."""
    picked: dict[str, object] = {}
    for key, names in (("road", ROADS), ("time", TIMES), ("weather", WEATHERS)):
        probs = dict(mix.get(key) or {names[0]: 1.0})  # type: ignore[call-overload]
        unknown = set(probs) - set(names)
        if unknown:
            raise ConfigError(
                f"data.source.conditions.{key}: unknown {sorted(unknown)}; allowed {', '.join(names)}"
            )
        p = np.array([float(probs.get(n, 0.0)) for n in names])
        if p.sum() <= 0 or (p < 0).any():
            raise ConfigError(f"data.source.conditions.{key} needs non-negative weights with a positive sum")
        picked[key] = names[int(rng.choice(len(names), p=p / p.sum()))]
    for key in ("shadows", "vehicle_ahead"):
        picked[key] = bool(rng.random() < float(mix.get(key, 0.0) or 0.0))  # type: ignore[arg-type]
    return Conditions(**picked)  # type: ignore[arg-type]


def paint_road(
    dx: np.ndarray,
    s_ahead: np.ndarray,
    half_width: float,
    asphalt: np.ndarray,
    grass: np.ndarray,
    road: str,
    rng: np.random.Generator,
) -> np.ndarray:
    """Ground colours per pixel from |lateral distance to the centreline| for a road type."""
    if road == "rural":
        ground = np.where((dx < half_width)[..., None], asphalt, grass)
        edge = (dx > half_width - LINE_WIDTH_M) & (dx < half_width)
        dashes = (np.mod(s_ahead, 12.0) < 4.0)[:, None] & (dx < LINE_WIDTH_M / 2)
        return np.where((edge | dashes)[..., None], WHITE, ground)
    if road == "highway":  # the car in the middle of three lanes: dashed lane lines, solid edges, a shoulder
        lane = rng.uniform(3.4, 3.8)
        outer = 1.5 * lane + 0.8
        ground = np.where((dx < outer)[..., None], asphalt * 0.8, grass * np.array([0.9, 0.85, 0.9]))
        edge = (dx > 1.5 * lane - LINE_WIDTH_M) & (dx < 1.5 * lane)
        lanes = (np.mod(s_ahead, 12.0) < 3.0)[:, None] & (np.abs(dx - lane / 2) < LINE_WIDTH_M / 2)
        return np.where((edge | lanes)[..., None], WHITE, ground)
    dirt = asphalt * np.array([1.15, 1.05, 0.85])  # unmarked: a soft edge over 0.5 m, no paint
    alpha = np.clip((half_width - dx) / 0.5 + 0.5, 0.0, 1.0)[..., None]
    return dirt * alpha + grass * (1 - alpha)


def cast_shadows(
    ground: np.ndarray, x_rel: np.ndarray, s_ahead: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Patches of shade from roadside trees: rectangles on the ground plane, so perspective is right."""
    shade = np.ones(x_rel.shape)
    for _ in range(int(rng.integers(2, 6))):
        s_a = s_ahead[-1] + rng.uniform(0.0, 35.0)
        length = rng.uniform(4.0, 18.0)
        side = rng.choice([-1.0, 1.0])
        x_a, x_b = sorted(side * rng.uniform(0.0, 9.0, size=2))
        inside = ((s_ahead >= s_a) & (s_ahead < s_a + length))[:, None] & (x_rel >= x_a) & (x_rel < x_b)
        shade = np.where(inside, rng.uniform(0.45, 0.65), shade)
    return ground * shade[..., None]


def place_vehicle(
    ground: np.ndarray,
    depth: np.ndarray,
    distance: np.ndarray,
    centre_x: np.ndarray,
    focal: float,
    night: bool,
    rng: np.random.Generator,
) -> None:
    """A car ahead in the lane: a box with a window band and tail lights, drawn in place with its depth."""
    d = rng.uniform(8.0, 40.0)
    row = int(np.argmin(np.abs(distance - d)))
    cx = float(np.interp(d, distance[::-1], centre_x[::-1]))
    w_px, h_px = focal * 1.8 / d, focal * 1.4 / d
    col = ground.shape[1] / 2 + focal * cx / d
    r0, c0, c1 = (
        max(0, int(row - h_px)),
        max(0, int(col - w_px / 2)),
        min(ground.shape[1], int(col + w_px / 2)),
    )
    if c1 <= c0 or row <= r0:
        return
    body = rng.uniform(20.0, 200.0, size=3) * (0.25 if night else 1.0)
    ground[r0:row, c0:c1] = body
    ground[r0 : r0 + max(1, int(0.35 * (row - r0))), c0:c1] = body * 0.4  # rear window
    lamp_rows = slice(r0 + int(0.55 * (row - r0)), r0 + int(0.75 * (row - r0)) + 1)
    lamp_w = max(1, int(0.18 * (c1 - c0)))
    lamp = np.array([255.0, 40.0, 30.0]) * (4.0 if night else 0.8)  # lit at night: survives the darkness
    ground[lamp_rows, c0 : c0 + lamp_w] = lamp
    ground[lamp_rows, c1 - lamp_w : c1] = lamp
    depth[r0:row, c0:c1] = d


def light_scene(
    sky: np.ndarray, ground: np.ndarray, x: np.ndarray, depth: np.ndarray, time: str, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Dusk: a warm, dimmer scene under an orange sky; night: near darkness and a headlight cone."""
    if time == "dusk":
        t = np.linspace(0.0, 1.0, len(sky))[:, None, None]
        sky = np.array([70.0, 60.0, 120.0]) * (1 - t) + np.array([250.0, 150.0, 90.0]) * t + 0 * sky
        warm = np.array([1.05, 0.8, 0.65]) * rng.uniform(0.45, 0.7)
        return sky, ground * warm
    if time == "night":
        sky = np.broadcast_to(np.array([8.0, 10.0, 25.0]), sky.shape).copy()
        spread = 0.22 * depth + 0.6
        cone = np.exp(-0.5 * (x / spread) ** 2) * np.exp(-depth / rng.uniform(25.0, 45.0))
        gain = 0.05 + 1.6 * np.clip(cone, 0.0, 1.0)
        return sky, ground * gain[..., None]
    return sky, ground


def weather_haze(depth: np.ndarray, weather: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel haze fraction and its colour: fog loses contrast within tens of metres."""
    if weather == "fog":
        return 1.0 - np.exp(-depth / rng.uniform(18.0, 50.0)), np.array([185.0, 188.0, 192.0])
    scale = 120.0 if weather == "rain" else 250.0
    return 1.0 - np.exp(-depth / scale), np.array([200.0, 215.0, 235.0])


def rain(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Darker, blurred frame with bright slanted streaks (on the supersampled image)."""
    h, w = image.shape[:2]
    image = gaussian_filter(image * 0.8, sigma=(1.2, 1.2, 0.0))
    n = int(rng.integers(150, 400)) * (h * w) // (132 * 400)
    length = rng.integers(6, 16, size=n)
    slant = rng.uniform(0.15, 0.4)
    r0, c0 = rng.integers(0, h, size=n), rng.integers(0, w, size=n)
    t = np.arange(16)[None, :]
    rows = (r0[:, None] + t)[t < length[:, None]]
    cols = (c0[:, None] + np.round(slant * t)).astype(np.int64)[t < length[:, None]]
    ok = (rows < h) & (cols < w)
    image[rows[ok], cols[ok]] = image[rows[ok], cols[ok]] * 0.55 + 210.0 * 0.45
    return image
