"""MC dropout over the paper's point regressor: MSE training, the T passes' mean and variance."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from bayesdrive.methods.base import Method, Predictive
from bayesdrive.moments import moments


class MCDropout(Method):
    """The default: one output, MSE; the predictive is the moments of the T stochastic passes."""

    name = "mc_dropout"

    def loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return F.mse_loss(out, y)

    def point(self, out: torch.Tensor) -> torch.Tensor:
        return out

    def predictive(self, out: torch.Tensor, scale: torch.Tensor | float) -> Predictive:
        mean, var = moments(out * scale)
        return Predictive(mean, var)
