"""Moments of T stochastic passes and of their equal-weight mixture, for torch tensors and numpy arrays.

The methods' predictives (tensors, in the sampler) and the sweep ensembles assembled from saved
predictions (arrays, in `analysis`) pool passes the same way, so both call here. Each type keeps its own
library's reductions (torch's `var` and numpy's `var` round differently in the last bit), so a number is
what that path always gave. No torch import: the analysis layer stays torch-free.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeVar

import numpy as np

if TYPE_CHECKING:
    import torch

Array = TypeVar("Array", "torch.Tensor", np.ndarray)


def moments(samples: Array) -> tuple[Array, Array]:
    """Mean and population variance (1/T) over the passes (dim 0)."""
    if isinstance(samples, np.ndarray):
        return samples.mean(0), samples.var(0)
    return samples.mean(0), samples.var(0, unbiased=False)  # a torch.Tensor


def mixture(means: Array, variances: Array) -> tuple[Array, Array, Array]:
    """Passes' (or members') means and variances (P, ...) as their mixture: its mean, aleatoric variance
    (the mean of the variances) and epistemic variance (the variance of the means); the two add up to its
    variance."""
    mean, epistemic = moments(means)
    return mean, variances.mean(0), epistemic
