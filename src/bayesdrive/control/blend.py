"""Uncertainty-weighted shared control: u = (1 - s) u_net + s u_human, s = clip(kappa * Var, 0, 1).

`human_share` is the paper's rule; `mode` picks a variant: `sigma` grows with the predictive standard
deviation instead of the variance, `smooth` saturates softly, s = 1 - exp(-kappa * Var), so small
variances already hand over a little and s never jumps to exactly 1. kappa = inf is the human-only
baseline (s = 1 everywhere), kappa = 0 the network-only one (s = 0).

`ConformalShare` (`control.share=conformal`) reads no variance: it hands over (s = 1) wherever the online
conformal interval of the network's command is wider than a tolerance in 1/m, a width that, unlike
kappa * Var, says how far off the command may be at a stated coverage. `NoveltyShare`
(`control.share=novelty`) reads neither: it hands over wherever the frame's novelty p-value (its feature
score ranked among the validation frames', bayesdrive.novelty) is at most delta, so on familiar frames it
hands over at rate at most delta, and wherever the road looks like nothing the network trained on.
`EitherShare` (`control.share=either`) hands over where either of the two does: the novelty rule sees an
unfamiliar road before the first error, the conformal one widens after errors the frame did not show.

Every rule names what it reads per frame (`reads`: the variance, the half-width, the novelty p-value) and
blends by one body (`Blend.blend`), so the simulator and the replay treat all rules alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from bayesdrive.errors import check

SHARE_MODES = ("variance", "sigma", "smooth")
CONFORMAL = "conformal"
NOVELTY = "novelty"
EITHER = "either"
SHARE_RULES = (*SHARE_MODES, CONFORMAL, NOVELTY, EITHER)  # every value of control.share
THRESHOLD_RULES = (CONFORMAL, NOVELTY, EITHER)  # rules named by thresholds, not by kappa
READINGS = ("var", "half_width", "novelty_p")  # what a rule may read per frame


def human_share(var: ArrayLike, kappa: float, mode: str = "variance") -> np.ndarray:
    """The human's share s of the command: grows with the network's predictive variance."""
    check(kappa >= 0, "control.kappa", ">= 0 (inf for human only)", kappa)
    check(mode in SHARE_MODES, "control.share", f"one of {', '.join(SHARE_MODES)}", mode)
    var = np.maximum(np.asarray(var, dtype=np.float64), 0.0)
    if math.isinf(kappa):
        return np.ones_like(var)
    if kappa == 0:
        return np.zeros_like(var)
    if mode == "sigma":
        return np.clip(kappa * np.sqrt(var), 0.0, 1.0)
    if mode == "smooth":
        return -np.expm1(-kappa * var)
    return np.clip(kappa * var, 0.0, 1.0)


class Blend:
    """The one blend body: u = (1 - s) u_net + s u_human with s = `share(reading)`; `reads` names the
    per-frame values the reading is made of (one: that array; two: a tuple in that order)."""

    reads: ClassVar[tuple[str, ...]]
    mode: str

    def share(self, reading: Any) -> np.ndarray:
        raise NotImplementedError

    def fields(self) -> dict[str, Any]:
        """What names the rule in a record (its knobs)."""
        raise NotImplementedError

    def reading(self, values: Mapping[str, Any]) -> Any:
        """This rule's reading out of every per-frame value the caller has (keys: READINGS)."""
        got = tuple(values[k] for k in self.reads)
        return got[0] if len(got) == 1 else got

    def blend(self, u_net: ArrayLike, u_human: ArrayLike, reading: Any) -> tuple[np.ndarray, np.ndarray]:
        """(u, s): the blended command and the human share used."""
        s = self.share(reading)
        return (1.0 - s) * np.asarray(u_net, dtype=np.float64) + s * np.asarray(u_human, dtype=np.float64), s


@dataclass(frozen=True)
class ShareRule(Blend):
    """s from a variance in (1/m)^2: the variance is first expressed in `var_unit`, so kappa is unitless.

    `var_unit` has no default: the apps pass the square of the network's label scale (the RMS road
    curvature it was trained on), so Var = var_unit means the network is as unsure as the signal is
    large; a silent 1.0 would read kappa in m^2 instead.
    """

    kappa: float
    var_unit: float
    mode: str = "variance"
    reads: ClassVar[tuple[str, ...]] = ("var",)

    def __post_init__(self) -> None:
        check(self.kappa >= 0, "control.kappa", ">= 0 (inf for human only)", self.kappa)
        check(self.mode in SHARE_MODES, "control.share", f"one of {', '.join(SHARE_MODES)}", self.mode)
        check(self.var_unit > 0, "control.var_unit", "> 0", self.var_unit)

    @property
    def policy(self) -> str:
        """network (kappa = 0), human (kappa = inf) or shared."""
        return "network" if self.kappa == 0 else "human" if math.isinf(self.kappa) else "shared"

    def fields(self) -> dict[str, Any]:
        return {"kappa": self.kappa, "var_unit": self.var_unit}

    def share(self, var: ArrayLike) -> np.ndarray:
        return human_share(np.asarray(var, dtype=np.float64) / self.var_unit, self.kappa, self.mode)


def variance_unit(var_unit: float | None, label_scale: float) -> float:
    """`control.var_unit`, or the square of the network's label scale where it is null."""
    return label_scale**2 if var_unit is None else float(var_unit)


@dataclass(frozen=True)
class ConformalShare(Blend):
    """s = 1 where the conformal interval's half-width (1/m) at `level` exceeds `tolerance`, else 0.

    The half-width comes from the frame's online conformal threshold (`control.intervals`); an unbounded
    interval hands over, tolerance = inf never does (network only).
    """

    tolerance: float
    level: float
    mode: str = CONFORMAL
    reads: ClassVar[tuple[str, ...]] = ("half_width",)

    def __post_init__(self) -> None:
        check(self.tolerance > 0, "control.tolerance", "> 0 (1/m)", self.tolerance)
        check(0 < self.level < 1, "control.level", "in (0, 1)", self.level)

    @property
    def policy(self) -> str:
        return "network" if math.isinf(self.tolerance) else "shared"

    @property
    def kappa(self) -> None:
        """No kappa: records write null, and the rule is named by share, tolerance and level."""
        return None

    def fields(self) -> dict[str, Any]:
        return {"tolerance": self.tolerance, "level": self.level}

    def share(self, half_width: ArrayLike) -> np.ndarray:
        """1 or 0: u is the network's or the human's command, never a mix."""
        return (np.asarray(half_width, dtype=np.float64) > self.tolerance).astype(np.float64)


@dataclass(frozen=True)
class NoveltyShare(Blend):
    """s = 1 where the frame's novelty p-value of `score` is <= `delta`, else 0 (delta = 0: never)."""

    delta: float
    score: str
    mode: str = NOVELTY
    reads: ClassVar[tuple[str, ...]] = ("novelty_p",)

    def __post_init__(self) -> None:
        check(0 <= self.delta < 1, "control.delta", "in [0, 1)", self.delta)

    @property
    def policy(self) -> str:
        return "network" if self.delta == 0 else "shared"

    @property
    def kappa(self) -> None:
        return None

    def fields(self) -> dict[str, Any]:
        return {"delta": self.delta, "score": self.score}

    def share(self, p: ArrayLike) -> np.ndarray:
        """1 or 0 from the frame's novelty p-value."""
        return (np.asarray(p, dtype=np.float64) <= self.delta).astype(np.float64)


@dataclass(frozen=True)
class EitherShare(Blend):
    """s = 1 where the novelty rule or the conformal rule hands over; its reading is (p, half-width)."""

    novelty: NoveltyShare
    conformal: ConformalShare
    mode: str = EITHER
    reads: ClassVar[tuple[str, ...]] = ("novelty_p", "half_width")

    @property
    def policy(self) -> str:
        return "network" if self.novelty.policy == self.conformal.policy == "network" else "shared"

    @property
    def kappa(self) -> None:
        return None

    @property
    def score(self) -> str:
        return self.novelty.score

    def fields(self) -> dict[str, Any]:
        return self.novelty.fields() | self.conformal.fields()

    def share(self, reading: tuple[ArrayLike, ArrayLike]) -> np.ndarray:
        p, half_width = reading
        return np.maximum(self.novelty.share(p), self.conformal.share(half_width))
