"""Learned noise (Kendall & Gal 2017): mean and log-variance, Gaussian NLL, optionally beta-NLL.

With MC dropout on top the total variance splits into aleatoric (mean of the predicted variances) and
epistemic (variance of the predicted means); beta-NLL (Seitzer et al. 2022) weights each frame's NLL by
its detached variance^beta, so frames the head calls noisy do not starve the mean of gradient.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from bayesdrive.errors import check
from bayesdrive.methods.base import Method, Predictive
from bayesdrive.moments import mixture

# Log-variance bounds in label scale (labels have RMS 1): below, a floor that keeps exp() finite; above, a
# smooth ceiling at std e^2 = 7.4 label RMS. Unbounded, the dropout noise on the hidden layers makes a few
# passes' log-variance large, and exp() turns them into variances that dominate the mean over the passes.
LOG_VAR_MIN, LOG_VAR_MAX = -15.0, 4.0


def log_variance(raw: torch.Tensor) -> torch.Tensor:
    """The head's raw value as a log-variance: identity well inside the bounds, smooth below the ceiling."""
    return (LOG_VAR_MAX - F.softplus(LOG_VAR_MAX - raw)).clamp_min(LOG_VAR_MIN)


def gaussian_nll_loss(y: torch.Tensor, mean: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """Per-element -log N(y; mean, exp(log_var)), the full form with its log(2 pi) / 2: the training loss
    in the log-variance the heads emit (the split metric is `metrics.uncertainty.gaussian_nll`)."""
    return 0.5 * (log_var + (y - mean) ** 2 * torch.exp(-log_var) + math.log(2 * math.pi))


def beta_weighted(nll: torch.Tensor, var: torch.Tensor, beta: float) -> torch.Tensor:
    """beta-NLL: each frame's NLL times its detached predicted variance^beta (beta = 0: the plain NLL)."""
    return nll * var.detach() ** beta if beta else nll


def split_variance(means: torch.Tensor, variances: torch.Tensor) -> Predictive:
    """Passes' means and variances (P, B) in 1/m: the mixture's mean, aleatoric + epistemic variance."""
    mean, aleatoric, epistemic = mixture(means, variances)
    return Predictive(mean, aleatoric + epistemic, {"aleatoric_var": aleatoric, "epistemic_var": epistemic})


class GaussianHead(Method):
    """Outputs (mean, log-variance) per frame; `beta` = 0 is the plain Gaussian NLL."""

    name = "gaussian_head"
    outputs = 2
    parts = ("aleatoric_var", "epistemic_var")

    def __init__(self, beta: float = 0.0) -> None:
        check(0.0 <= beta <= 1.0, "method.beta", "in [0, 1]", beta)
        self.beta = float(beta)

    def loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        log_var = log_variance(out[..., 1])
        return beta_weighted(gaussian_nll_loss(y, out[..., 0], log_var), torch.exp(log_var), self.beta).mean()

    def point(self, out: torch.Tensor) -> torch.Tensor:
        return out[..., 0]

    def predictive(self, out: torch.Tensor, scale: torch.Tensor | float) -> Predictive:
        return split_variance(out[..., 0] * scale, torch.exp(log_variance(out[..., 1])) * scale**2)
