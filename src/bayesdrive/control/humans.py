"""Simulated human drivers: an ideal curvature command made human by delay, noise and lapses.

The ideal command is what the driver would steer given what they see: on the simulated road the road
curvature plus a lane-keeping correction (`LaneFeedback`), on a recorded drive the recorded command.
`SimulatedHuman.respond` then makes it human, in this order:
- preview: on the road the feedforward is the curvature `preview_s` seconds ahead (drivers look ahead,
  which hides part of their reaction time);
- reaction time: the command acted on is the ideal of `reaction_s` seconds ago;
- noise: Gaussian, `noise_std` (1/m) per step;
- lapses: at a rate of `lapse_rate_hz` the driver looks away for an exponential time of mean `lapse_s`
  and holds the last command.
All zero is the expert: the ground-truth command, on time.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayesdrive.errors import ConfigError, check, input_error


@dataclass(frozen=True)
class LaneFeedback:
    """Lateral correction u = -k_e e - k_psi psi, tuned as a 2nd-order system (omega_n rad/s, zeta).

    In the small-angle Frenet model e'' = v^2 (u - k), so these gains give the lateral offset e the
    natural frequency omega_n and damping ratio zeta at every speed.
    """

    omega_n: float = 1.0
    zeta: float = 0.9

    def __post_init__(self) -> None:
        for key in ("omega_n", "zeta"):
            check(getattr(self, key) >= 0, f"control.feedback.{key}", ">= 0", getattr(self, key))

    def correction(self, offset: float, yaw: float, speed: float) -> float:
        """Curvature (1/m) that steers back: offset e (m, + = left of centre), yaw psi (rad, + = left)."""
        k_e = (self.omega_n / speed) ** 2
        k_psi = 2.0 * self.zeta * self.omega_n / speed
        return -k_e * offset - k_psi * yaw


@dataclass
class SimulatedHuman:
    """A driver model; `reset` before each drive (it keeps a delay line and the lapse state)."""

    name: str = "expert"
    noise_std: float = 0.0
    reaction_s: float = 0.0
    lapse_rate_hz: float = 0.0
    lapse_s: float = 1.0
    preview_s: float = 0.0

    def __post_init__(self) -> None:
        for key in ("noise_std", "reaction_s", "lapse_rate_hz", "preview_s"):
            check(getattr(self, key) >= 0, f"human.{key}", ">= 0", getattr(self, key))
        check(self.lapse_s > 0, "human.lapse_s", "> 0", self.lapse_s)
        self.reset(0.05, 0)

    def reset(self, dt: float, seed: int) -> None:
        self.dt = dt
        self.rng = np.random.default_rng([seed, 0x4855])
        delay = int(round(self.reaction_s / dt))
        self._line: collections.deque[float] = collections.deque(maxlen=delay + 1)
        self._last: float | None = None
        self._lapse_left = 0.0
        self.lapsing = False

    def respond(self, ideal: float) -> float:
        """The command the driver gives this step for the ideal command `ideal` (1/m)."""
        self._line.append(float(ideal))
        delayed = self._line[0]  # the ideal of `reaction_s` ago (the oldest until the line fills)
        noise = self.rng.standard_normal() * self.noise_std
        start_lapse = self.rng.random() < -math.expm1(-self.lapse_rate_hz * self.dt)
        length = self.rng.exponential(self.lapse_s)
        if self._lapse_left <= 0 and start_lapse and self._last is not None:
            self._lapse_left = length
        self.lapsing = self._lapse_left > 0
        if self.lapsing:
            self._lapse_left -= self.dt
            return float(self._last)  # type: ignore[arg-type]
        self._last = delayed + noise
        return self._last

    def track(self, ideal: np.ndarray, dt: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Responses to a whole sequence of ideal commands (a recorded drive) and the lapse mask."""
        self.reset(dt, seed)
        out, lapsing = np.empty(len(ideal)), np.zeros(len(ideal), dtype=bool)
        for i, value in enumerate(ideal):
            out[i] = self.respond(float(value))
            lapsing[i] = self.lapsing
        return out, lapsing


def build_human(node: Any) -> SimulatedHuman:
    """The `human` group of any app (conf/human) as a driver; a bad value gives its one-line error."""
    import hydra

    try:
        return hydra.utils.instantiate(node)
    except Exception as err:  # instantiate wraps the ConfigError of the dataclass
        cause = input_error(err)
        if cause is None:
            raise ConfigError("human: " + " ".join(str(err).split())) from err
        raise cause from None
