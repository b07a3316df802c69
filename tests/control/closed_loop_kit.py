"""Closed-loop building blocks for the control tests: short episodes on a fixed road (no fixtures)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from bayesdrive.control import LaneFeedback, ShareRule, SimulatedHuman
from bayesdrive.control.perception import NetworkPerception, OraclePerception
from bayesdrive.control.simulator import Episode, Schedule
from bayesdrive.control.world import Bicycle, CarCamera, Road
from bayesdrive.data.vehicle import Vehicle
from bayesdrive.metrics.recalibration import Recalibration
from bayesdrive.models.predictor import Predictor

ROAD_SEED = 3  # a road that curves both ways in its first 200 m


class BrokenPredictor(Predictor):
    """A 'network' that always predicts a hard left turn and knows it is unsure (Var = 1e-2)."""

    def __init__(self) -> None:
        super().__init__(torch.nn.Identity(), torch.tensor(0.02), Recalibration())  # the raw variance

    def raw(self, x: torch.Tensor, samples: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.full((len(x),), 0.05), torch.full((len(x),), 1e-2)


def make_episode(
    kappa: float = 0.0,
    perception: Any = None,
    human: SimulatedHuman | None = None,
    steps: int = 80,
    conditions: Any = ((0.0, "clear"),),
    size: tuple[int, int] = (33, 100),
) -> Episode:
    """`steps` steps at 20 Hz and 15 m/s on road ROAD_SEED; oracle with no error and the expert by default."""
    return Episode(
        road=Road.generate(400.0, ROAD_SEED),
        bicycle=Bicycle(Vehicle()),
        camera=CarCamera(size=size),
        perception=perception if perception is not None else OraclePerception(var={"clear": 0.0}),
        human=human or SimulatedHuman(),
        rule=ShareRule(kappa, var_unit=4e-4),
        feedback=LaneFeedback(),
        hz=20.0,
        duration_s=steps / 20.0,
        schedule=Schedule(conditions),
    )


def broken() -> NetworkPerception:
    return NetworkPerception(BrokenPredictor(), samples=1)


def max_offset(trace: dict[str, np.ndarray]) -> float:
    return float(np.max(np.abs(trace["e"])))
