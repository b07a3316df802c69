"""Closed-loop episode: render the car's view, predict, blend with the simulated human, move the car.

Each step (1 / hz s): the camera draws the frame from the car's pose (conditions switch on a time
schedule), the perception predicts curvature mean and variance, the human responds to the ideal command
(true road curvature plus lane feedback), the share rule blends, the bicycle moves. The network's command
is its curvature plus, when `net_feedback`, the same lane feedback on the simulator's offset and heading
(a lane-keeping estimate the car is assumed to have): without it curvature-only steering drifts out of
any lane, whatever the network's quality.

With `intervals` each step also has the conformal half-width of the network's command: the threshold is
read before the step's command and the human's command of the step, its label, joins the tracker after
it, so no step's interval knows the commands of that step or later (`FrameIntervals`); the conformal
rule hands over on it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from bayesdrive import stopping
from bayesdrive.control.blend import Blend
from bayesdrive.control.humans import LaneFeedback, SimulatedHuman
from bayesdrive.control.intervals import FrameIntervals
from bayesdrive.control.perception import Perception
from bayesdrive.control.world import Bicycle, CarCamera, CarState, Road, parse_condition
from bayesdrive.errors import ConfigError

TRACE_KEYS = (
    "t",
    "s",
    "e",
    "psi",
    "wheel",
    "k_road",
    "mean",
    "var",
    "share",
    "half_width",  # of the network's command's conformal interval, 1/m (NaN without intervals)
    "novelty_p",  # the frame's novelty p-value (control.share=novelty or either; NaN otherwise)
    "u_net",
    "u_human",
    "u",
    "lapsing",
)


@dataclass(frozen=True)
class Schedule:
    """Conditions over time: [[start_s, name], ...], sorted; the first entry should start at 0."""

    entries: Sequence[Sequence[object]] = ((0.0, "clear"),)

    def __post_init__(self) -> None:
        times = [float(t) for t, _ in self.entries]  # type: ignore[arg-type]
        if not times or times != sorted(times):
            raise ConfigError(
                f"sim.conditions must be a non-empty list of [start_s, name] sorted by time, "
                f"got {list(self.entries)!r}"
            )
        for _, name in self.entries:
            parse_condition(str(name))

    def at(self, t: float) -> str:
        name = str(self.entries[0][1])
        for start, entry in self.entries:
            if t >= float(start):  # type: ignore[arg-type]
                name = str(entry)
        return name


@dataclass
class Episode:
    """Everything one closed-loop drive needs; `run` returns the per-step trace and kept frames."""

    road: Road
    bicycle: Bicycle
    camera: CarCamera
    perception: Perception
    human: SimulatedHuman
    rule: Blend
    feedback: LaneFeedback = field(default_factory=LaneFeedback)
    net_feedback: bool = True
    hz: float = 20.0
    duration_s: float = 30.0
    abort_m: float = 8.0
    schedule: Schedule = field(default_factory=Schedule)
    intervals: FrameIntervals | None = None  # conformal intervals of the network's command

    def __post_init__(self) -> None:
        if not self.hz > 0 or not self.duration_s > 0:
            raise ConfigError(f"sim.hz and sim.duration_s must be > 0, got {self.hz!r}, {self.duration_s!r}")
        if "half_width" in self.rule.reads and self.intervals is None:
            raise ConfigError(f"control.share={self.rule.mode} needs conformal intervals (conformal.kind)")

    def run(self, seed: int, keep_every: int = 0) -> tuple[dict[str, np.ndarray], list[np.ndarray]]:
        dt, v = 1.0 / self.hz, self.bicycle.speed_mps
        steps = int(round(self.duration_s * self.hz))
        self.perception.reset(seed, dt)
        self.human.reset(dt, seed)
        if self.intervals is not None:
            self.intervals.start()
        state = CarState()
        rows: dict[str, list[float]] = {k: [] for k in TRACE_KEYS}
        conditions: list[str] = []
        frames: list[np.ndarray] = []
        for step in range(steps):
            stopping.check()  # a step is the episode's safe point
            t = step * dt
            if state.s + 50.0 > self.road.length_m or abs(state.e) > self.abort_m:
                break  # off the end of the generated road, or off the road altogether
            condition = self.schedule.at(t)
            k_road = self.road.curvature_at(state.s)
            frame = self.camera.frame(self.road, state, condition, seed)
            mean, var = (
                float(a[0]) for a in self.perception.predict(frame[None], np.array([k_road]), [condition])
            )
            correction = self.feedback.correction(state.e, state.psi, v)
            u_net = mean + (correction if self.net_feedback else 0.0)
            k_seen = self.road.curvature_at(state.s + v * self.human.preview_s)
            u_human = self.human.respond(k_seen + correction)
            # frame t's threshold comes from the labels of frames < t - delay: read before its command
            half_width = self.intervals.half_width(var) if self.intervals is not None else math.nan
            novelty_p = math.nan
            if "novelty_p" in self.rule.reads:
                novelty_p = float(self.perception.novelty(frame[None], self.rule.score)[0])
            reading = self.rule.reading({"var": var, "half_width": half_width, "novelty_p": novelty_p})
            u, share = (float(a) for a in self.rule.blend(u_net, u_human, reading))
            if self.intervals is not None:
                self.intervals.update(u_human, u_net)  # the person's command of frame t is its label
            if keep_every and step % keep_every == 0:
                frames.append(frame)
            for key, value in zip(
                TRACE_KEYS,
                (
                    t,
                    state.s,
                    state.e,
                    state.psi,
                    state.wheel,
                    k_road,
                    mean,
                    var,
                    share,
                    half_width,
                    novelty_p,
                    u_net,
                    u_human,
                    u,
                    self.human.lapsing,
                ),
                strict=True,
            ):
                rows[key].append(float(value))
            conditions.append(condition)
            state = self.bicycle.step(state, u, self.road, dt)
        trace = {k: np.asarray(v_, dtype=np.float64) for k, v_ in rows.items()}
        trace["condition"] = np.asarray(conditions, dtype=str)
        trace["end_s"] = np.asarray(state.s)
        return trace, frames
