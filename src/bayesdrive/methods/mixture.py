"""A K-component Gaussian mixture over the curvature (the paper's future work), with MC dropout on top.

Each pass gives weights, means and log-variances of K components. The predictive is the mixture of all
T x K components (weights / T): its mean, and its variance split into aleatoric (the mean of the passes'
mixture variances, the spread of the components included: where the road forks that spread is the
driver's choice, not the network's ignorance) and epistemic (the variance of the passes' mixture means).
Per frame it also reports how much the weights move over the passes (`weight_spread`, the components'
mean standard deviation) and whether two components that each carry at least `threshold` of the mean
weight are apart by more than the sum of their standard deviations (`multimodal_fraction`, whose split
mean is the fraction of such frames; two equal Gaussians make a two-peaked density from about there on).
"""

from __future__ import annotations

import torch

from bayesdrive.errors import check
from bayesdrive.methods.base import Method, Predictive
from bayesdrive.methods.gaussian_head import beta_weighted, gaussian_nll_loss, log_variance, split_variance


def mixture_moments(
    w: torch.Tensor, mean: torch.Tensor, var: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and variance of each mixture (weights, means, variances over the last dim)."""
    m = (w * mean).sum(-1)
    return m, (w * (var + (mean - m.unsqueeze(-1)) ** 2)).sum(-1)


class Mixture(Method):
    """Outputs K logits, K means and K log-variances per frame; trained by the mixture NLL (`beta` > 0:
    beta-NLL, each frame weighted by its detached mixture variance^beta, as in the Gaussian head)."""

    name = "mixture"
    parts = ("aleatoric_var", "epistemic_var", "weight_spread", "multimodal_fraction")

    def __init__(self, components: int = 3, threshold: float = 0.2, beta: float = 0.0) -> None:
        check(components >= 1, "method.components", ">= 1", components)
        check(0.0 < threshold <= 0.5, "method.threshold", "in (0, 0.5]", threshold)
        check(0.0 <= beta <= 1.0, "method.beta", "in [0, 1]", beta)
        self.components, self.threshold, self.beta = int(components), float(threshold), float(beta)
        self.outputs = 3 * self.components

    def split(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(log-weights, means, log-variances), each (..., K)."""
        logits, mean, log_var = out.split(self.components, dim=-1)
        return torch.log_softmax(logits, -1), mean, log_variance(log_var)

    def loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        log_w, mean, log_var = self.split(out)
        nll = -torch.logsumexp(log_w - gaussian_nll_loss(y.unsqueeze(-1), mean, log_var), -1)
        return beta_weighted(nll, mixture_moments(log_w.exp(), mean, torch.exp(log_var))[1], self.beta).mean()

    def multimodal(self, w: torch.Tensor, mean: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
        """(B,) 1.0 where two components of weight >= threshold are apart by more than sigma_i + sigma_j."""
        heavy = w >= self.threshold
        sigma = var.sqrt()
        apart = (mean.unsqueeze(-1) - mean.unsqueeze(-2)).abs() > sigma.unsqueeze(-1) + sigma.unsqueeze(-2)
        return (heavy.unsqueeze(-1) & heavy.unsqueeze(-2) & apart).flatten(1).any(-1).float()

    def point(self, out: torch.Tensor) -> torch.Tensor:
        log_w, mean, _ = self.split(out)
        return (log_w.exp() * mean).sum(-1)

    def predictive(self, out: torch.Tensor, scale: torch.Tensor | float) -> Predictive:
        log_w, mean, log_var = self.split(out)
        w, mean, var = log_w.exp(), mean * scale, torch.exp(log_var) * scale**2
        p = split_variance(*mixture_moments(w, mean, var))  # over the passes' (T, B) mixture moments
        p.parts["weight_spread"] = w.std(0, unbiased=False).mean(-1)
        p.parts["multimodal_fraction"] = self.multimodal(w.mean(0), mean.mean(0), var.mean(0))
        return p
