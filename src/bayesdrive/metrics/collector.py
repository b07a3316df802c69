"""A torchmetrics container that gathers per-frame predictions across batches and DDP ranks.

Every metric needs the whole split (medians, ranks, quantiles), so the states are concatenated and
synced, and the scalar metrics are computed once from them. An uncertainty method's per-frame parts
(`aleatoric_var`, ...) travel as further named states. Frame indices travel with the values so
that frames a distributed sampler repeated to pad its shards are counted once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat


class PredictionGatherer(Metric):
    full_state_update = False

    def __init__(self, parts: Sequence[str] = ()) -> None:
        super().__init__()
        self.values = ("target", "mean", "var", *parts)
        for name in ("index", *self.values):
            self.add_state(name, default=[], dist_reduce_fx="cat")

    def update(
        self,
        index: torch.Tensor,
        target: torch.Tensor,
        mean: torch.Tensor,
        var: torch.Tensor,
        parts: dict[str, torch.Tensor] | None = None,
    ) -> None:
        self.index.append(index.detach().long().flatten())
        values = {"target": target, "mean": mean, "var": var} | (parts or {})
        for name in self.values:
            getattr(self, name).append(values[name].detach().double().flatten())

    def compute(self) -> dict[str, np.ndarray]:
        """Arrays sorted by frame index, each frame once."""
        if len(self.index) == 0:  # a list before a DDP sync, one tensor after it
            return {k: np.zeros(0) for k in ("index", *self.values)}
        index = dim_zero_cat(self.index).cpu().numpy()
        arrays = {k: dim_zero_cat(getattr(self, k)).cpu().numpy() for k in self.values}
        index, first = np.unique(index, return_index=True)
        return {"index": index} | {k: v[first] for k, v in arrays.items()}
