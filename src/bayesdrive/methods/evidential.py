"""Deep evidential regression (Amini et al. 2020): a normal-inverse-gamma head (gamma, nu, alpha, beta).

One pass gives a Student-t predictive with aleatoric beta / (alpha - 1) and epistemic
beta / (nu (alpha - 1)); with MC dropout on top the spread of gamma over the passes adds to the epistemic
part. The loss is the NIG negative log marginal likelihood plus `lam` times the evidence regulariser
|y - gamma| (2 nu + alpha), which shrinks the evidence where the error is large.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from bayesdrive.errors import check
from bayesdrive.methods.base import Method, Predictive
from bayesdrive.moments import moments

EPS = 1e-6


def nig(out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Raw outputs (..., 4) to (gamma, nu > 0, alpha > 1, beta > 0) in label scale."""
    gamma, nu, alpha, beta = out.unbind(-1)
    return gamma, F.softplus(nu) + EPS, F.softplus(alpha) + 1.0 + EPS, F.softplus(beta) + EPS


def nig_nll(
    y: torch.Tensor, gamma: torch.Tensor, nu: torch.Tensor, alpha: torch.Tensor, beta: torch.Tensor
) -> torch.Tensor:
    """Per-element -log St(y; gamma, beta (1 + nu) / (nu alpha), 2 alpha): the NIG marginal likelihood."""
    omega = 2.0 * beta * (1.0 + nu)
    return (
        0.5 * torch.log(math.pi / nu)
        - alpha * torch.log(omega)
        + (alpha + 0.5) * torch.log(nu * (y - gamma) ** 2 + omega)
        + torch.lgamma(alpha)
        - torch.lgamma(alpha + 0.5)
    )


def evidence_regulariser(
    y: torch.Tensor, gamma: torch.Tensor, nu: torch.Tensor, alpha: torch.Tensor
) -> torch.Tensor:
    return (y - gamma).abs() * (2.0 * nu + alpha)


class Evidential(Method):
    """NIG head; `lam` weighs the evidence regulariser (Amini et al. use 0.01 to 0.1)."""

    name = "evidential"
    outputs = 4
    parts = ("aleatoric_var", "epistemic_var")

    def __init__(self, lam: float = 0.01) -> None:
        check(lam > 0.0, "method.lam", "> 0 (the evidence regulariser's weight)", lam)
        self.lam = float(lam)

    def loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        gamma, nu, alpha, beta = nig(out)
        nll = nig_nll(y, gamma, nu, alpha, beta)
        return (nll + self.lam * evidence_regulariser(y, gamma, nu, alpha)).mean()

    def point(self, out: torch.Tensor) -> torch.Tensor:
        return out[..., 0]

    def predictive(self, out: torch.Tensor, scale: torch.Tensor | float) -> Predictive:
        gamma, nu, alpha, beta = nig(out)
        mean, spread = moments(gamma * scale)
        aleatoric_t = beta * scale**2 / (alpha - 1.0)
        aleatoric, epistemic = aleatoric_t.mean(0), (aleatoric_t / nu).mean(0) + spread
        parts = {"aleatoric_var": aleatoric, "epistemic_var": epistemic}
        return Predictive(mean, aleatoric + epistemic, parts)
