"""Does the predictive variance grow where training data are scarce (the paper's Fig. 3 right)?

The training-label density at a frame's label is the histogram density of the training labels in the bin
the frame's label falls in (0 outside the training range). Its Spearman correlation with the frame's
predictive variance is negative when the network is less certain where it saw fewer examples.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.stats import spearmanr

DENSITY_BINS = 41  # as the run's label histogram (data/label_histogram.json)
SCARCE_FRACTION = 0.25  # the ratio compares the scarcest and the densest quarter of the frames


def label_density(train_labels: np.ndarray, labels: np.ndarray, bins: int = DENSITY_BINS) -> np.ndarray:
    """Histogram density (1 / label unit) of `train_labels` at each of `labels`."""
    train_labels = np.asarray(train_labels, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.float64)
    lo, hi = float(train_labels.min()), float(train_labels.max())
    if hi <= lo:  # one training value: a bin around it
        lo, hi = lo - 0.5 * max(abs(lo), 1e-6), hi + 0.5 * max(abs(hi), 1e-6)
    density, edges = np.histogram(train_labels, bins=bins, range=(lo, hi), density=True)
    which = np.clip(np.searchsorted(edges, labels, side="right") - 1, 0, bins - 1)
    return np.where((labels >= lo) & (labels <= hi), density[which], 0.0)


def scarcity_summary(
    train_labels: np.ndarray, arrays: Mapping[str, np.ndarray]
) -> dict[str, float | int | None]:
    """`density_spearman`: Spearman rho of the variance against the training-label density at each frame's
    label; `var_ratio`: median variance of the scarcest quarter of frames over that of the densest quarter.
    None where the variance or the density does not vary (a deterministic network, one label) or there
    are fewer than 3 frames."""
    var = np.asarray(arrays["var"], dtype=np.float64)
    target = np.asarray(arrays["target"], dtype=np.float64)
    out: dict[str, float | int | None] = {"density_spearman": None, "var_ratio": None, "n": int(len(var))}
    if len(var) < 3 or len(np.asarray(train_labels)) == 0 or np.ptp(var) == 0:
        return out
    density = label_density(train_labels, target)
    if np.ptp(density) == 0:  # every frame in one bin: nothing to rank
        return out
    rho = spearmanr(var, density).statistic
    order = np.argsort(density, kind="stable")
    k = max(1, int(len(var) * SCARCE_FRACTION))
    dense = float(np.median(var[order[-k:]]))
    return out | {
        "density_spearman": float(rho) if np.isfinite(rho) else None,
        "var_ratio": float(np.median(var[order[:k]])) / dense if dense > 0 else None,
    }
