"""Metrics per driving condition, and how well the predictive variance flags held-out conditions."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.stats import rankdata

from bayesdrive.metrics.uncertainty import rmse, split_metrics


def metric_names(tags: Mapping[str, np.ndarray]) -> dict[tuple[str, str], str]:
    """A metric name per (tag, value): the value itself, or `tag_value` where values repeat across tags."""
    pairs = [(k, str(v)) for k, vals in tags.items() for v in np.unique(vals) if str(v)]
    values = [v for _, v in pairs]
    return {(k, v): v if values.count(v) == 1 else f"{k}_{v}" for k, v in pairs}


def condition_metrics(arrays: Mapping[str, np.ndarray], tags: Mapping[str, np.ndarray]) -> dict[str, dict]:
    """`split_metrics` of the frames of each condition; `tags` are per global frame index."""
    index = np.asarray(arrays["index"], dtype=np.int64)
    out = {}
    for (key, value), name in metric_names(tags).items():
        mask = np.asarray(tags[key])[index] == value
        if mask.any():
            sub = {k: np.asarray(arrays[k])[mask] for k in ("target", "mean", "var")}
            out[name] = split_metrics(sub["target"], sub["mean"], sub["var"]) | {"n": int(mask.sum())}
    return out


def auroc(score: np.ndarray, positive: np.ndarray) -> float | None:
    """Area under the ROC curve of `score` separating positives from negatives (ties count half)."""
    positive = np.asarray(positive, dtype=bool)
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if not n_pos or not n_neg:
        return None
    ranks = rankdata(np.asarray(score, dtype=np.float64))
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


NOVELTY_PREFIX = "novelty_"  # a per-frame score column `novelty_<name>` (its p-value: `novelty_p_<name>`)


def novelty_scores(arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Name -> per-frame score of every novelty column a split's arrays hold (p-values excluded)."""
    return {
        k.removeprefix(NOVELTY_PREFIX): np.asarray(v, dtype=np.float64)
        for k, v in arrays.items()
        if k.startswith(NOVELTY_PREFIX) and not k.startswith(NOVELTY_PREFIX + "p_")
    }


def ood_summary(arrays: Mapping[str, np.ndarray], heldout: np.ndarray) -> dict[str, float | int | None]:
    """Do the variance and the novelty scores rise on frames of held-out conditions? AUROC of each, and
    the mean var of each group."""
    index = np.asarray(arrays["index"], dtype=np.int64)
    out_mask = np.asarray(heldout, dtype=bool)[index]
    var = np.asarray(arrays["var"], dtype=np.float64)
    target, pred = np.asarray(arrays["target"]), np.asarray(arrays["mean"])

    def mean(x: np.ndarray) -> float | None:
        return float(x.mean()) if len(x) else None

    return {
        "auroc_var": auroc(var, out_mask),
        **{f"auroc_{name}": auroc(score, out_mask) for name, score in novelty_scores(arrays).items()},
        "n_in": int((~out_mask).sum()),
        "n_out": int(out_mask.sum()),
        "var_in": mean(var[~out_mask]),
        "var_out": mean(var[out_mask]),
        "rmse_in": None if not (~out_mask).any() else rmse(target[~out_mask], pred[~out_mask]),
        "rmse_out": None if not out_mask.any() else rmse(target[out_mask], pred[out_mask]),
    }


def alarm_summary(
    arrays: Mapping[str, np.ndarray], familiar: np.ndarray, bad_error: float, delta: float
) -> dict[str, float | int | None]:
    """Per p-value column, handing over at p <= delta: the false-alarm rate on `familiar` frames (bounded
    by delta on frames like the validation ones), the fraction of all frames it flags, and the fraction of
    badly predicted frames (|error| > `bad_error`) it flags."""
    familiar = np.asarray(familiar, dtype=bool)
    bad = np.abs(np.asarray(arrays["target"]) - np.asarray(arrays["mean"])) > bad_error
    out: dict[str, float | int | None] = {
        "delta": delta,
        "n_familiar": int(familiar.sum()),
        "n_bad": int(bad.sum()),
    }
    for key, p in arrays.items():
        if not key.startswith(NOVELTY_PREFIX + "p_"):
            continue
        flagged = np.asarray(p, dtype=np.float64) <= delta
        name = key.removeprefix(NOVELTY_PREFIX + "p_")
        out[f"flagged_{name}"] = float(flagged.mean()) if len(flagged) else None
        out[f"false_alarm_{name}"] = float(flagged[familiar].mean()) if familiar.any() else None
        out[f"flags_bad_{name}"] = float(flagged[bad].mean()) if bad.any() else None
    return out
