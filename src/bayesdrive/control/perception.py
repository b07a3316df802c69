"""What the car believes about the road: predictive mean and variance of the curvature (1/m) per frame.

`NetworkPerception` asks a trained network's `Predictor` (MC dropout) about the camera frame.
`OraclePerception` (`ckpt=null`) needs no training: it knows the true curvature and errs by a
persistent Gaussian error whose variance it reports honestly, one variance per condition (small in
clear weather, large at night or in fog), so the blend and the hand-over can be studied without a
network. Both take the whole batch of one drive (replay) or one frame (closed loop).

`calibration` gives the validation frames that calibrate conformal intervals: the checkpoint's stored
final validation predictions for the network; for the oracle, draws of its own error model in clear
weather (it has no validation split, and its error model is all there is to know about it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import torch

from bayesdrive.data.preprocess import to_color
from bayesdrive.errors import ConfigError, check
from bayesdrive.models.predictor import Predictor
from bayesdrive.seeding import derived_seed


class Perception(Protocol):
    label_scale: float
    method: str | None  # the network's uncertainty method; None for the oracle
    novelty_kinds: list[str]  # the novelty scores `novelty` can read (the checkpoint scorer's kinds)

    def reset(self, seed: int, dt: float) -> None: ...

    def calibration(self, seed: int, dt: float) -> dict[str, np.ndarray] | None: ...

    def predict(
        self, frames: np.ndarray, truth: np.ndarray, conditions: list[str]
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def novelty(self, frames: np.ndarray, score: str) -> np.ndarray: ...


def to_tensor(frames: np.ndarray, color: str = "rgb") -> torch.Tensor:
    """uint8 RGB (B, H, W, 3) frames as the network's input: its colour space, CHW in [-1, 1], as
    FrameDataset gives them."""
    image = np.ascontiguousarray(to_color(np.asarray(frames), color))
    return torch.from_numpy(image).permute(0, 3, 1, 2).float().div_(127.5).sub_(1.0)


@dataclass
class OraclePerception:
    """True curvature plus an AR(1) error of std sqrt(variance(condition)), correlation `correlation_s`."""

    var: dict[str, float] = field(default_factory=lambda: {"clear": 1e-6, "night": 4e-4, "fog": 2e-4})
    correlation_s: float = 1.0
    label_scale: float = 0.02
    method: str | None = None  # no network, no uncertainty method
    novelty_kinds: list[str] = field(default_factory=list)  # no features, no novelty

    def __post_init__(self) -> None:
        for name, value in self.var.items():
            check(value >= 0, f"perception.oracle.var.{name}", ">= 0", value)
        check(self.correlation_s >= 0, "perception.oracle.correlation_s", ">= 0", self.correlation_s)
        self.reset(0, 0.05)

    def reset(self, seed: int, dt: float) -> None:
        self.rng = np.random.default_rng([seed, 0x4F52])
        self.rho = math.exp(-dt / self.correlation_s) if self.correlation_s > 0 else 0.0
        self._z = 0.0

    def variance(self, condition: str) -> float:
        """var['clear'] plus the entry of each `+`-joined part of the condition name that has one."""
        parts = [p for p in condition.split("+") if p != "clear"]
        return float(self.var.get("clear", 0.0)) + sum(float(self.var.get(p, 0.0)) for p in parts)

    def calibration(self, seed: int, dt: float, frames: int = 1000) -> dict[str, np.ndarray]:
        """`frames` clear-weather predictions of a road of zero curvature, seeded by `seed`, as one drive
        in time order: independent draws of this oracle's error (its AR(1) process without the
        correlation, the same marginal), so 1000 frames are 1000 samples of it, not 50 s of one."""
        twin = OraclePerception(dict(self.var), 0.0, self.label_scale)
        twin.reset(seed, dt)
        truth = np.zeros(frames)
        mean, var = twin.predict(np.empty((frames, 0)), truth, ["clear"] * frames)
        drive = {"drive": np.full(frames, "oracle"), "time_s": np.arange(frames) * dt}
        return {"target": truth, "mean": mean, "var": var} | drive

    def predict(
        self, frames: np.ndarray, truth: np.ndarray, conditions: list[str]
    ) -> tuple[np.ndarray, np.ndarray]:
        var = np.array([self.variance(c) for c in conditions])
        z = np.empty(len(truth))
        for i in range(len(truth)):  # one error process along the drive
            self._z = self.rho * self._z + math.sqrt(1 - self.rho**2) * self.rng.standard_normal()
            z[i] = self._z
        return np.asarray(truth, dtype=np.float64) + np.sqrt(var) * z, var

    def novelty(self, frames: np.ndarray, score: str) -> np.ndarray:
        raise ConfigError("control.share=novelty needs a network (ckpt=...): the oracle has no features")


def check_score(score: str, kinds: list[str]) -> None:
    """`control.score` must be one of the checkpoint scorer's kinds (they are the scorer's to name)."""
    if score not in kinds:
        have = f"one of the checkpoint's novelty scores ({', '.join(kinds)})" if kinds else "a novelty score"
        raise ConfigError(
            f"control.score={score}: must be {have}"
            + ("" if kinds else "; the checkpoint holds no novelty scorer (train.py fits one by default)")
        )


class NetworkPerception:
    """The predictive of a trained network: T = `samples` passes per frame, variance as recalibrated, or
    only the method's epistemic part (`uncertainty=epistemic`, raw), for the share rule to read."""

    def __init__(
        self,
        predictor: Predictor,
        samples: int,
        batch: int = 256,
        color: str = "rgb",
        uncertainty: str = "total",
        calibration: dict[str, np.ndarray] | None = None,
    ) -> None:
        check(samples >= 1, "mc.samples", ">= 1", samples)
        self.part = None if uncertainty == "total" else f"{uncertainty}_var"
        if self.part is not None and self.part not in predictor.method.parts:
            raise ConfigError(
                f"control.uncertainty={uncertainty} needs a method with that variance part, "
                f"got method={predictor.method.name}"
            )
        self.color = color  # the colour space the network was trained in (data.color)
        self.predictor = predictor
        self.samples = int(samples)
        self.batch = batch
        self.label_scale = float(predictor.label_scale)
        self.method = predictor.method.name
        self.novelty_kinds = list(predictor.novelty.names) if predictor.novelty is not None else []
        self.validation = calibration  # the checkpoint's final validation predictions, if it holds them

    def reset(self, seed: int, dt: float) -> None:
        torch.manual_seed(derived_seed(seed, "drive-mc"))

    def calibration(self, seed: int, dt: float) -> dict[str, np.ndarray] | None:
        return self.validation

    def predict(
        self, frames: np.ndarray, truth: np.ndarray, conditions: list[str]
    ) -> tuple[np.ndarray, np.ndarray]:
        parts = [
            self._predict(to_tensor(frames[start : start + self.batch], self.color))
            for start in range(0, len(frames), self.batch)
        ]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def novelty(self, frames: np.ndarray, score: str) -> np.ndarray:
        """The novelty p-value of `score` per frame (one deterministic pass of the network per batch)."""
        check_score(score, self.novelty_kinds)
        key = f"novelty_p_{score}"
        return np.concatenate(
            [
                self.predictor.novelty_columns(to_tensor(frames[start : start + self.batch], self.color))[key]
                for start in range(0, len(frames), self.batch)
            ]
        )

    def _predict(self, x: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        if self.part is None:
            return self.predictor.predict(x, self.samples)
        p = self.predictor.predictive(x, self.samples)
        return p.mean.double().numpy(), p.parts[self.part].double().numpy()
