"""What every uncertainty method answers: its head size, its training loss, and its predictive.

The module, the `Predictor` and the metrics ask a `Method` and never branch on which one it is: a new
method is one module here and one `conf/method/*.yaml`. Outputs are the network's raw values in the
label scale it regresses in (curvature / label_scale); `predictive` returns 1/m and 1/m^2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn


@dataclass
class Predictive:
    """Per frame: predictive mean (1/m), total variance before recalibration (1/m^2), named extras.

    `parts` holds per-frame values whose split mean is a metric of the same name (`aleatoric_var`,
    `epistemic_var`, ...); where a method has both variance parts they add up to `var`.
    """

    mean: torch.Tensor
    var: torch.Tensor
    parts: dict[str, torch.Tensor] = field(default_factory=dict)


class Method:
    """MC dropout over a point regressor is the base case; heads override what differs."""

    name = "method"
    outputs = 1  # values the network's last layer emits per frame
    parts: tuple[str, ...] = ()  # names of `Predictive.parts`, each a registered metric
    exportable = True  # export.py traces the sampler over the network's declared blocks

    def adapt(self, net: nn.Module) -> nn.Module:
        """The network this method trains: `net` with its last layer sized to `outputs`."""
        return net if self.outputs == 1 else net.with_outputs(self.outputs)  # type: ignore[operator]

    def loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Training loss of float32 outputs (B, outputs) or (B,) against labels (B,) in label scale."""
        raise NotImplementedError

    def point(self, out: torch.Tensor) -> torch.Tensor:
        """(B,) point prediction in label scale: what the logged training MSE is taken of."""
        raise NotImplementedError

    def predictive(self, out: torch.Tensor, scale: torch.Tensor | float) -> Predictive:
        """From T passes' outputs (T, B, ...) and the label scale: mean, variance and parts in 1/m."""
        raise NotImplementedError
