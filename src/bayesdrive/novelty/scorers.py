"""Distance-aware scores of one layer's features, fitted on the training frames: higher = less familiar.

Each scorer reads features already standardised with the training frames' mean and std (`Standardizer`),
so one layer's units do not swamp another's, and returns a log-scale score (a log distance or a negative
log density) that `NoveltyScorer` reads against the reference validation frames' spread of it.

- `mahalanobis`: log squared Mahalanobis distance to the training mean, Ledoit-Wolf shrunk covariance
  (Lee et al. 2018), from scikit-learn;
- `gmm`: negative log density of a full-covariance Gaussian mixture (DDU, Mukhoti et al. 2023),
  scikit-learn's EM, its number of components chosen on the validation frames' likelihood among the
  sizes the training frames can support;
- `knn`: log distance to the k-th nearest training frame (Sun et al. 2022), exact, in torch. On the
  standardised features themselves: Sun et al. normalise a classifier's non-negative penultimate features
  to unit length, which on centred pre-activations would throw away the distance from the centre.
Each also gives a `depth`: a squared-distance-like quantity >= 0 (the squared Mahalanobis distance, twice
the negative log density above the mixture's floor, the squared k-th distance) whose cube root is near
normal on familiar frames (Wilson & Hilferty 1931: for a Gaussian's squared distance exactly chi-square).
`NoveltyScorer` reads that cube root in both tails; the log scale would stretch the lower tail without
bound, so that in a few dimensions a familiar frame near the centre would read as far out as a novel one.
A scorer's `state()` is tensors and numbers only: it travels in a checkpoint (`torch.load(weights_only)`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from sklearn.covariance import EmpiricalCovariance, LedoitWolf
from sklearn.mixture import GaussianMixture

from bayesdrive.errors import ConfigError

EPS = 1e-12


def _tensor(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float64))


class Standardizer:
    """Training mean and std per feature; a constant feature keeps scale 1 (its deviations still count)."""

    def __init__(self, center: np.ndarray, scale: np.ndarray) -> None:
        self.center, self.scale = np.asarray(center, np.float64), np.asarray(scale, np.float64)

    @classmethod
    def fit(cls, x: np.ndarray) -> Standardizer:
        scale = x.std(0)
        return cls(x.mean(0), np.where(scale > 1e-8 * max(float(scale.max(initial=0.0)), 1.0), scale, 1.0))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, np.float64) - self.center) / self.scale

    def state(self) -> dict[str, Any]:
        return {"center": _tensor(self.center), "scale": _tensor(self.scale)}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Standardizer:
        return cls(state["center"].numpy(), state["scale"].numpy())


class Mahalanobis:
    name = "mahalanobis"

    def __init__(self, mean: np.ndarray, precision: np.ndarray) -> None:
        self.mean, self.precision = np.asarray(mean, np.float64), np.asarray(precision, np.float64)

    @classmethod
    def fit(cls, train: np.ndarray, val: np.ndarray, *, shrinkage: bool = True, layer: str = "", **_: Any):
        del val
        if shrinkage:
            est = LedoitWolf().fit(train)
        else:
            rank = np.linalg.matrix_rank(np.cov(train, rowvar=False)) if len(train) > 1 else 0
            if rank < train.shape[1]:
                raise ConfigError(
                    f"novelty.shrinkage=false: the covariance of {layer}'s {train.shape[1]} features over "
                    f"{len(train)} training frames is singular (rank {rank}); set novelty.shrinkage=true"
                )
            est = EmpiricalCovariance().fit(train)
        return cls(est.location_, est.precision_)

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distance to the training mean."""
        d = np.asarray(x, np.float64) - self.mean
        return np.einsum("ij,jk,ik->i", d, self.precision, d)

    def score(self, x: np.ndarray) -> np.ndarray:
        return np.log(self.distance(x) + EPS)

    def depth(self, x: np.ndarray) -> np.ndarray:
        return self.distance(x)

    def state(self) -> dict[str, Any]:
        return {"mean": _tensor(self.mean), "precision": _tensor(self.precision)}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Mahalanobis:
        return cls(state["mean"].numpy(), state["precision"].numpy())


class GaussianMixtureDensity:
    name = "gmm"
    REG_COVAR = 1e-3  # added to the diagonal of each component's covariance (standardised features)

    def __init__(self, mixture: GaussianMixture, validation_ll: dict[int, float] | None = None) -> None:
        self.mixture = mixture
        self.validation_ll = validation_ll or {}

    @classmethod
    def fit(
        cls, train: np.ndarray, val: np.ndarray, *, components: Sequence[int] = (1,), seed: int = 0, **_: Any
    ) -> GaussianMixtureDensity:
        """The mixture of the grid size with the highest mean validation log-likelihood (no OOD data); a
        size is tried only where each component has more training frames than the features have dims
        (c (d + 1) <= n: else its full covariance is the regulariser, not the data), in increasing order
        until the likelihood falls (it rises, then falls, with the size: the larger ones cost the most)."""
        grid = sorted({int(c) for c in components if int(c) * (train.shape[1] + 1) <= len(train)}) or [1]
        fits, ll = {}, {}
        for c in grid:
            fits[c] = GaussianMixture(
                c, covariance_type="full", reg_covar=cls.REG_COVAR, random_state=seed
            ).fit(train)
            ll[c] = float(fits[c].score(val)) if len(val) else float(fits[c].score(train))
            if len(ll) > 1 and ll[c] < max(ll.values()):
                break
        return cls(fits[max(ll, key=ll.__getitem__)], ll)

    def refit(self, train: np.ndarray, seed: int = 0) -> GaussianMixtureDensity:
        """This mixture's size fitted on other frames (a fold's), EM started from this one's parameters:
        the frames overlap, so it converges in a few steps where a fresh start takes tens."""
        m = self.mixture
        warm = GaussianMixture(
            m.n_components, covariance_type="full", reg_covar=self.REG_COVAR, random_state=seed,
            weights_init=m.weights_, means_init=m.means_, precisions_init=m.precisions_,
        )  # fmt: skip
        return GaussianMixtureDensity(warm.fit(train))

    def score(self, x: np.ndarray) -> np.ndarray:
        return -self.mixture.score_samples(np.asarray(x, np.float64))

    def depth(self, x: np.ndarray) -> np.ndarray:
        """2 (score - floor), the floor -log sum_k w_k N_k(mu_k) bounding the score below: for one
        component exactly the squared Mahalanobis distance to its mean."""
        m = self.mixture
        d = m.means_.shape[1]
        log_peak = np.log(m.weights_) - 0.5 * d * np.log(2 * np.pi)
        log_peak += np.log(np.diagonal(m.precisions_cholesky_, axis1=1, axis2=2)).sum(1)
        floor = -float(np.logaddexp.reduce(log_peak))
        return np.maximum(2.0 * (self.score(x) - floor), 0.0)

    def state(self) -> dict[str, Any]:
        m = self.mixture
        return {
            "weights": _tensor(m.weights_),
            "means": _tensor(m.means_),
            "covariances": _tensor(m.covariances_),
            "precisions_cholesky": _tensor(m.precisions_cholesky_),
            "validation_ll": {str(c): v for c, v in self.validation_ll.items()},
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> GaussianMixtureDensity:
        """scikit-learn's own mixture with the fitted parameters set: `score_samples` stays its code."""
        weights = state["weights"].numpy()
        m = GaussianMixture(len(weights), covariance_type="full")
        m.weights_, m.means_ = weights, state["means"].numpy()
        m.covariances_ = state["covariances"].numpy()
        m.precisions_cholesky_ = state["precisions_cholesky"].numpy()
        m.converged_, m.n_iter_, m.lower_bound_ = True, 0, 0.0
        return cls(m, {int(c): float(v) for c, v in state.get("validation_ll", {}).items()})


class NearestNeighbours:
    name = "knn"
    BLOCK = 4096  # query rows per distance block: memory ~ BLOCK x training frames x 8 bytes

    def __init__(self, bank: torch.Tensor, k: int) -> None:
        self.bank, self.k = bank, int(k)

    @classmethod
    def fit(cls, train: np.ndarray, val: np.ndarray, *, k: int = 10, **_: Any) -> NearestNeighbours:
        del val
        if not 1 <= k < len(train):
            raise ConfigError(f"novelty.k must be in [1, {len(train) - 1}] (training frames - 1), got {k}")
        return cls(_tensor(train), k)

    def kth_distance(self, x: np.ndarray, k: int | None = None) -> np.ndarray:
        """Distance to the k-th nearest training frame, exact (blocks of `BLOCK` queries)."""
        k = k or self.k
        q = _tensor(np.asarray(x, np.float64))
        out = [torch.cdist(b, self.bank).topk(k, largest=False).values[:, -1] for b in q.split(self.BLOCK)]
        return torch.cat(out).numpy() if out else np.zeros(0)

    def score(self, x: np.ndarray) -> np.ndarray:
        return np.log(self.kth_distance(x) + EPS)

    def depth(self, x: np.ndarray) -> np.ndarray:
        return self.kth_distance(x) ** 2

    def state(self) -> dict[str, Any]:
        return {"bank": self.bank.clone(), "k": self.k}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> NearestNeighbours:
        return cls(state["bank"], int(state["k"]))


SCORERS = {c.name: c for c in (Mahalanobis, GaussianMixtureDensity, NearestNeighbours)}
