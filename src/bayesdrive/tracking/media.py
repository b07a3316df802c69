"""What one evaluation looks like in W&B: the uncertainty figures as images and a table of frames.

The figures come from `bayesdrive.figures` (the same ones the sweep reports draw); they are
rendered to PNG here because wandb's own Figure conversion needs pyplot, which the figures avoid.
"""

from __future__ import annotations

import io
import logging
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from bayesdrive import figures

log = logging.getLogger(__name__)

TABLE_COLUMNS = ("frame", "truth", "mean", "sigma", "condition")
STRAIGHT_BELOW = 2e-3  # |curvature| in 1/m under which a frame counts as straight road (radius > 500 m)


def figure_image(fig: Figure, dpi: int = 100) -> Image.Image:
    """The Figure as an RGB PIL image (closes nothing: Agg figures are freed with the object)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    buf.seek(0)
    return Image.open(buf).convert("RGB")


def evaluation_figures(
    arrays: Mapping[str, np.ndarray], curves: Mapping[str, Any], split: str
) -> dict[str, Figure]:
    """The per-split figures: prediction bands, variance over the histogram, reliability, sparsification.

    A figure that cannot be drawn from these arrays is left out with a warning: tracking never fails a job.
    """
    target, mean, var = arrays["target"], arrays["mean"], arrays["var"]
    draw = {
        "prediction_bands": lambda: figures.prediction_bands(
            target, mean, var, title=f"{split}: predictive mean"
        ),
        "variance": lambda: figures.variance_histogram(target, var, title=f"{split}: predictive variance"),
        "reliability": lambda: figures.reliability_curve(
            curves["reliability"], title=f"{split}: reliability"
        ),
        "sparsification": lambda: figures.sparsification_curve(
            curves["sparsification"], title=f"{split}: sparsification"
        ),
    }
    out = {}
    for key, make in draw.items():
        if key in ("reliability", "sparsification") and not curves.get(key):
            continue
        try:
            out[key] = make()
        except (ValueError, FloatingPointError) as err:
            log.warning("W&B: %s figure of %s not drawn: %s", key, split, err)
    return out


def frame_conditions(
    index: np.ndarray, target: np.ndarray, tags: Mapping[str, np.ndarray] | None
) -> list[str]:
    """Per-frame condition: the source's tags (`weather=rain,light=dusk`), else the turn from the truth."""
    if tags:
        return [",".join(f"{k}={v[i]}" for k, v in sorted(tags.items())) for i in index]
    return ["straight" if abs(k) < STRAIGHT_BELOW else ("left" if k > 0 else "right") for k in target]


def sample_rows(n: int, rows: int, seed: int) -> np.ndarray:
    """Up to `rows` positions out of n, drawn without replacement from `seed`, in frame order."""
    if n <= rows:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=rows, replace=False))


def prediction_rows(
    arrays: Mapping[str, np.ndarray], rows: int, seed: int, tags: Mapping[str, np.ndarray] | None = None
) -> list[list[Any]]:
    """Table rows (frame, truth, mean, sigma, condition) for a seeded sample of the split's frames."""
    pick = sample_rows(len(arrays["index"]), rows, seed)
    index = np.asarray(arrays["index"])[pick]
    target = np.asarray(arrays["target"], dtype=np.float64)[pick]
    mean = np.asarray(arrays["mean"], dtype=np.float64)[pick]
    sigma = np.sqrt(np.clip(np.asarray(arrays["var"], dtype=np.float64)[pick], 0.0, None))
    conditions = frame_conditions(index, target, tags)
    return [
        [int(i), float(t), float(m), float(s), c]
        for i, t, m, s, c in zip(index, target, mean, sigma, conditions, strict=True)
    ]
