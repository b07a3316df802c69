"""Learned noise (Kendall & Gal 2017): mean and log-variance, Gaussian NLL, optionally beta-NLL.

With MC dropout on top the total variance splits into aleatoric (mean of the predicted variances) and
epistemic (variance of the predicted means); beta-NLL (Seitzer et al. 2022) weights each frame's NLL by
its detached variance^beta, so frames the head calls noisy do not starve the mean of gradient.
"""

from __future__ import annotations

import math

import torch

from bayesdrive.methods.base import Method, Predictive, check, tensor_moments

LOG_VAR_LIMIT = 15.0  # |log-variance| in label scale: keeps exp() finite in bf16-trained heads


def log_variance(raw: torch.Tensor) -> torch.Tensor:
    return raw.clamp(-LOG_VAR_LIMIT, LOG_VAR_LIMIT)


def gaussian_nll(y: torch.Tensor, mean: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """Per-element -log N(y; mean, exp(log_var)), the full form with its log(2 pi) / 2."""
    return 0.5 * (log_var + (y - mean) ** 2 * torch.exp(-log_var) + math.log(2 * math.pi))


def split_variance(means: torch.Tensor, variances: torch.Tensor) -> Predictive:
    """Passes' means and variances (P, B) in 1/m: the mixture's mean, aleatoric + epistemic variance."""
    mean, epistemic = tensor_moments(means)
    aleatoric = variances.mean(0)
    return Predictive(mean, aleatoric + epistemic, {"aleatoric_var": aleatoric, "epistemic_var": epistemic})


class GaussianHead(Method):
    """Outputs (mean, log-variance) per frame; `beta` = 0 is the plain Gaussian NLL."""

    name = "gaussian_head"
    outputs = 2
    parts = ("aleatoric_var", "epistemic_var")

    def __init__(self, beta: float = 0.0) -> None:
        check(0.0 <= beta <= 1.0, "beta", "in [0, 1]", beta)
        self.beta = float(beta)

    def loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        log_var = log_variance(out[..., 1])
        nll = gaussian_nll(y, out[..., 0], log_var)
        if self.beta:
            nll = nll * torch.exp(log_var.detach() * self.beta)
        return nll.mean()

    def point(self, out: torch.Tensor) -> torch.Tensor:
        return out[..., 0]

    def predictive(self, out: torch.Tensor, scale: torch.Tensor | float) -> Predictive:
        return split_variance(out[..., 0] * scale, torch.exp(log_variance(out[..., 1])) * scale**2)
