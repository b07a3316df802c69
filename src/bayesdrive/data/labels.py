"""Curvature label distribution per split (saved with each run) and inverse-density rebalancing weights."""

from __future__ import annotations

import numpy as np

from bayesdrive.data.frames import SPLITS, FrameSet


def histogram_edges(labels: np.ndarray, bins: int = 41) -> np.ndarray:
    """Symmetric bin edges around zero covering every label."""
    top = float(np.max(np.abs(labels))) if len(labels) else 0.0
    top = top * 1.0001 if top > 0 else 1e-3
    return np.linspace(-top, top, bins + 1)


def label_histograms(frames: FrameSet, bins: int = 41) -> dict[str, dict[str, list[float]]]:
    """{split: {edges, counts}} over shared edges, so the splits' distributions compare bin by bin."""
    labels = np.asarray(frames.labels, dtype=np.float64)
    edges = histogram_edges(labels[np.isin(frames.split, SPLITS)], bins)
    out = {}
    for split in SPLITS:
        counts, _ = np.histogram(labels[frames.indices(split)], bins=edges)
        out[split] = {"edges": edges.tolist(), "counts": counts.tolist()}
    return out


def inverse_density_weights(labels: np.ndarray, bins: int = 21) -> np.ndarray:
    """Sampling weight per frame, 1 / (frames in its curvature bin): each occupied bin equally likely."""
    edges = histogram_edges(labels, bins)
    which = np.clip(np.digitize(labels, edges[1:-1]), 0, bins - 1)
    counts = np.bincount(which, minlength=bins)
    weights = 1.0 / counts[which]
    return weights / weights.sum()


def plot_histograms(hist: dict[str, dict[str, list[float]]], path: str) -> None:
    """The label-distribution panel: one step curve per split, density normalised."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    for split, h in hist.items():
        counts = np.asarray(h["counts"], dtype=float)
        if counts.sum():
            ax.stairs(counts / counts.sum(), h["edges"], label=f"{split} ({int(counts.sum())})")
    ax.set_xlabel("inverse turning radius 1/R (1/m, + = left)")
    ax.set_ylabel("fraction of frames")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def smoothed_training_labels(frames: FrameSet, window_s: float, max_gap_s: float = 1.0) -> np.ndarray:
    """Labels with each training frame's replaced by the centred `window_s` moving average of its run.

    Keyboard-driven simulator logs steer in spikes (tap, release) while the road curves smoothly: the
    spike is not visible in the frame, so regressing it only adds label noise. A run is a stretch of one
    drive's training frames without a time gap over `max_gap_s`; validation and test labels stay raw,
    so metrics are always against what the driver did.
    """
    labels = np.asarray(frames.labels, dtype=np.float64).copy()
    train = np.flatnonzero(frames.split == "train")
    for drive in np.unique(frames.drive[train]):
        rows = train[frames.drive[train] == drive]
        rows = rows[np.argsort(frames.time_s[rows], kind="stable")]
        t = np.asarray(frames.time_s[rows], dtype=np.float64)
        for run in np.split(np.arange(len(rows)), np.flatnonzero(np.diff(t) > max_gap_s) + 1):
            tr, y = t[run], labels[rows[run]]
            lo = np.searchsorted(tr, tr - window_s / 2, side="left")
            hi = np.searchsorted(tr, tr + window_s / 2, side="right")
            csum = np.concatenate([[0.0], np.cumsum(y)])
            labels[rows[run]] = (csum[hi] - csum[lo]) / (hi - lo)
    return labels.astype(np.asarray(frames.labels).dtype)
