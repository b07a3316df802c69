"""The paper's figures as pure functions: arrays (or metrics.json curve dicts) in, a matplotlib Figure out.

Figures are built with `matplotlib.figure.Figure` on the Agg canvas, never through pyplot, so they hold
no global state, are safe in worker processes and are freed by garbage collection. Save with
`fig.savefig(path)` or pass the Figure to an image logger.

Curve arguments accept either one curve dict (as in `metrics.json` `curves[split]["reliability"]`) or a
mapping label -> curve dict, so one call overlays several dropout types. Sweep reports (`analysis`), W&B
media (`tracking`) and evaluate (`apps.evaluate`) all draw from here, so this module imports none of them.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402
from scipy import stats  # noqa: E402

from bayesdrive.conformal.summary import level_key, time_order, window_coverage  # noqa: E402
from bayesdrive.metrics.registry import T_FIGURE  # noqa: E402

SIGMAS = (0.5, 1.0, 1.5)
CURVATURE_LABEL = "ground-truth curvature (1/m)"
T_LABEL = "T (MC samples)"
KAPPA_LABEL = "kappa (Var in units of label_scale$^2$)"
KAPPA_CURVES = {"rmse": "blended-command RMSE (1/m)", "human_share": "mean human share s"}  # key: y label


def new_figure(
    width: float = 6.0, height: float = 4.0, rows: int = 1, cols: int = 1, **kwargs: Any
) -> tuple[Figure, Any]:
    """A Figure on an Agg canvas with its axes (an Axes, or an array of them for a grid)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=True, **kwargs)
    return fig, axes


def _legend(ax: Axes, **kwargs: Any) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, **kwargs)


def _labelled(curves: Mapping[str, Any], key: str) -> dict[str, Mapping[str, Any]]:
    """One curve dict (has `key`) becomes {"": curve}; a mapping label -> curve is returned as is."""
    return {"": curves} if key in curves else dict(curves)


def _binned(x: np.ndarray, y: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Bin centres over the range of x and the mean of y per bin (NaN where a bin is empty)."""
    lo, hi = (float(x.min()), float(x.max())) if len(x) else (0.0, 1.0)
    if hi - lo <= 1e-12 * max(abs(lo), 1.0):  # one value: one bin around it
        lo, hi = lo - 0.5 * max(abs(lo), 1e-6), hi + 0.5 * max(abs(hi), 1e-6)
    edges = np.linspace(lo, hi, bins + 1)
    which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    counts = np.bincount(which, minlength=bins)
    sums = np.bincount(which, weights=y, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(counts > 0, sums / counts, np.nan)
    return 0.5 * (edges[1:] + edges[:-1]), means


def prediction_bands(
    target: ArrayLike,
    mean: ArrayLike,
    var: ArrayLike,
    sigmas: Sequence[float] = SIGMAS,
    bins: int = 40,
    title: str = "",
) -> Figure:
    """Predictive mean against ground truth with +-k sigma bands (the paper's Fig. 3 centre).

    Frames are binned by ground truth; per bin the line is the average predictive mean and each band is
    mean +- k * average sigma. The faint dots are the per-frame means.
    """
    target, mean, var = (np.asarray(a, dtype=np.float64).ravel() for a in (target, mean, var))
    centres, mu = _binned(target, mean, bins)
    _, sd = _binned(target, np.sqrt(np.clip(var, 0.0, None)), bins)
    ok = np.isfinite(mu)
    fig, ax = new_figure()
    ax.scatter(target, mean, s=3, alpha=0.15, color="tab:blue", linewidths=0, label="per-frame mean")
    for k, alpha in zip(sorted(sigmas, reverse=True), np.linspace(0.15, 0.35, len(sigmas)), strict=True):
        ax.fill_between(
            centres[ok],
            (mu - k * sd)[ok],
            (mu + k * sd)[ok],
            color="tab:blue",
            alpha=alpha,
            linewidth=0,
            label=f"$\\pm{k:g}\\sigma$",
        )
    ax.plot(centres[ok], mu[ok], color="tab:blue", lw=1.5, label="predictive mean")
    lo, hi = (float(target.min()), float(target.max())) if len(target) else (0.0, 1.0)
    ax.plot([lo, hi], [lo, hi], color="black", lw=0.8, ls="--", label="ideal")
    ax.set(xlabel=CURVATURE_LABEL, ylabel="predicted curvature (1/m)", title=title or "Predictive mean")
    _legend(ax, loc="upper left")
    return fig


def variance_histogram(target: ArrayLike, var: ArrayLike, bins: int = 40, title: str = "") -> Figure:
    """Predictive variance against ground truth (top) over the ground-truth histogram (bottom).

    The paper's Fig. 3 right: variance should rise where training data are scarce (sharp curves).
    """
    target, var = (np.asarray(a, dtype=np.float64).ravel() for a in (target, var))
    fig, (top, bottom) = new_figure(6.0, 5.0, rows=2, sharex=True, height_ratios=[2, 1])
    top.scatter(target, var, s=3, alpha=0.2, color="tab:red", linewidths=0, label="per frame")
    centres, mv = _binned(target, var, bins)
    ok = np.isfinite(mv)
    top.plot(centres[ok], mv[ok], color="tab:red", lw=1.5, label="bin mean")
    top.set(ylabel="predictive variance (1/m$^2$)", title=title or "Predictive variance")
    _legend(top)
    bottom.hist(target, bins=bins, color="grey")
    bottom.set(xlabel=CURVATURE_LABEL, ylabel="frames")
    return fig


def reliability_curve(curves: Mapping[str, Any], title: str = "") -> Figure:
    """Observed against expected quantile coverage; the diagonal is perfect calibration.

    `curves`: one `{"expected": [...], "observed": [...]}` dict or label -> such dict.
    """
    fig, ax = new_figure(4.5, 4.5)
    ax.plot([0, 1], [0, 1], color="black", lw=0.8, ls="--", label="ideal")
    for label, curve in _labelled(curves, "expected").items():
        if curve:
            ax.plot(curve["expected"], curve["observed"], marker="o", ms=3, label=label or None)
    ax.set(
        xlim=(0, 1),
        ylim=(0, 1),
        xlabel="expected quantile",
        ylabel="observed fraction",
        title=title or "Reliability",
    )
    _legend(ax)
    return fig


def sparsification_curve(curves: Mapping[str, Any], title: str = "") -> Figure:
    """RMSE of the kept frames (relative to all) as the most uncertain are removed, with the oracle.

    `curves`: one `{"fraction_removed", "rmse_by_uncertainty", "rmse_oracle"}` dict or label -> such dict.
    """
    fig, ax = new_figure()
    for i, (label, curve) in enumerate(_labelled(curves, "fraction_removed").items()):
        if not curve:
            continue
        color = f"C{i}"
        prefix = f"{label}: " if label else ""
        ax.plot(
            curve["fraction_removed"],
            curve["rmse_by_uncertainty"],
            color=color,
            label=f"{prefix}by uncertainty",
        )
        ax.plot(curve["fraction_removed"], curve["rmse_oracle"], color=color, ls=":", label=f"{prefix}oracle")
    ax.set(
        xlabel="fraction of frames removed",
        ylabel="relative RMSE of the rest",
        title=title or "Sparsification",
    )
    _legend(ax)
    return fig


def padded(rows: Sequence[ArrayLike]) -> np.ndarray:
    """Ragged per-seed curves (a run may stop early) as a (runs, longest) array padded with NaN."""
    arrays = [np.asarray(r, dtype=np.float64).ravel() for r in rows]
    out = np.full((len(arrays), max((len(a) for a in arrays), default=0)), np.nan)
    for i, a in enumerate(arrays):
        out[i, : len(a)] = a
    return out


def mean_band(values: ArrayLike, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column mean and Student-t confidence band over rows (NaN ignored; no band where n < 2)."""
    values = np.atleast_2d(np.asarray(values, dtype=np.float64))
    n = np.sum(np.isfinite(values), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns give NaN, which is what we want
        mean = np.nanmean(values, axis=0)
        sd = np.nanstd(values, axis=0, ddof=1)
    half = stats.t.ppf(0.5 + level / 2, np.maximum(n - 1, 1)) * sd / np.sqrt(np.maximum(n, 1))
    half = np.where(n > 1, half, 0.0)
    return mean, mean - half, mean + half


def _plot_band(ax: Axes, x: np.ndarray, values: np.ndarray, label: str, color: str, ls: str = "-") -> None:
    mean, lo, hi = mean_band(values)
    ax.plot(x, mean, color=color, ls=ls, label=label)
    ax.fill_between(x, lo, hi, color=color, alpha=0.2, linewidth=0)


def loss_curves(
    groups: Mapping[str, Mapping[str, Any]],
    title: str = "",
    log_y: bool = True,
    zero_level: float | None = None,
) -> Figure:
    """Train (dashed) and val (solid) loss per epoch, mean and 95% CI band over seeds (Fig. 3 left).

    `groups`: label -> {"train_loss": runs, "val_loss": runs}, where runs is one curve or a sequence of
    per-seed curves (ragged allowed: runs that stopped early count only for the epochs they have).
    `zero_level`: the val MSE of predicting zero curvature, drawn as a reference line: a curve on it
    learned nothing.
    """
    fig, ax = new_figure()
    for i, (label, curves) in enumerate(groups.items()):
        for key, ls, name in (("train_loss", "--", "train"), ("val_loss", "-", "val")):
            runs = curves.get(key)
            if runs is None or len(runs) == 0:
                continue
            values = padded(runs) if np.ndim(runs[0]) else np.atleast_2d(np.asarray(runs, dtype=np.float64))
            if values.size:
                x = np.arange(1, values.shape[1] + 1)
                _plot_band(ax, x, values, f"{label} {name}".strip(), f"C{i}", ls)
    if zero_level is not None and np.isfinite(zero_level) and zero_level > 0:
        ax.axhline(zero_level, color="black", lw=0.8, ls=":", label="predict zero (val)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set(xlabel="epoch", ylabel="MSE loss (1/m$^2$)", title=title or "Loss curves")
    if log_y:
        ax.set_yscale("log")
    _legend(ax)
    return fig


def metric_curve(
    x: ArrayLike,
    groups: Mapping[str, ArrayLike],
    xlabel: str,
    ylabel: str,
    title: str = "",
    log_x: bool = False,
) -> Figure:
    """A metric against a swept parameter (T, kappa), mean and 95% CI band over runs per group.

    `groups`: label -> values of shape (len(x),) for one run or (runs, len(x)).
    """
    x = np.asarray(x, dtype=np.float64)
    fig, ax = new_figure()
    for i, (label, values) in enumerate(groups.items()):
        _plot_band(ax, x, np.atleast_2d(np.asarray(values, dtype=np.float64)), label, f"C{i}")
        ax.scatter(x, mean_band(values)[0], color=f"C{i}", s=10)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title or f"{ylabel} against {xlabel}")
    if log_x:
        ax.set_xscale("log")
    if groups:
        _legend(ax)
    return fig


def heatmap(
    values: ArrayLike,
    row_labels: Sequence[Any],
    col_labels: Sequence[Any],
    row_name: str,
    col_name: str,
    title: str = "",
    fmt: str = "{:.4g}",
    cmap: str = "viridis",
) -> Figure:
    """A (rows, cols) grid of a metric with the value printed in each cell (NaN cells stay blank)."""
    values = np.asarray(values, dtype=np.float64)
    fig, ax = new_figure(1.2 + 1.1 * max(len(col_labels), 1), 1.0 + 0.7 * max(len(row_labels), 1))
    masked = np.ma.masked_invalid(values)
    image = ax.imshow(masked, cmap=cmap, aspect="auto", origin="lower")
    fig.colorbar(image, ax=ax)
    ax.set_xticks(range(len(col_labels)), [str(c) for c in col_labels])
    ax.set_yticks(range(len(row_labels)), [str(r) for r in row_labels])
    ax.set(xlabel=col_name, ylabel=row_name, title=title)
    for (r, c), v in np.ndenumerate(values):
        if np.isfinite(v):
            ax.text(c, r, fmt.format(v), ha="center", va="center", fontsize=7, color="white")
    return fig


def _on_grid(
    groups: Mapping[str, Sequence[Mapping[str, Any]]], get: Callable[[Mapping[str, Any]], tuple[Any, Any]]
) -> tuple[list[float], dict[str, np.ndarray]]:
    """The first entry's x grid and, per group, the (entries, len(x)) values of the entries on that grid
    (None, as a metric undefined at T = 1, becomes a gap)."""
    grid: list[float] | None = None
    out = {}
    for label, entries in groups.items():
        rows = []
        for entry in entries:
            x, y = get(entry)
            grid = list(x) if grid is None else grid
            if list(x) == grid:
                rows.append([np.nan if v is None else v for v in y])
        if rows:
            out[label] = np.asarray(rows, dtype=np.float64)
    return grid or [], out


def evaluation_curves(
    groups: Mapping[str, Sequence[Mapping[str, Any]]], metrics: Sequence[str] = T_FIGURE, split: str = ""
) -> dict[tuple[str, str], Figure]:
    """evaluate.py's curves of checkpoint entries (`evaluation.json` `checkpoints`), one curve per group:
    ("t", metric) each metric against T, ("kappa", key) the blended command against kappa.

    `groups`: label -> entries; a curve is the mean and 95% CI band over its group's entries. Entries on
    another grid than the first entry's are left out, since one axis holds every curve.
    """
    out = {}
    for metric in metrics:
        grid, values = _on_grid(groups, lambda e, m=metric: (e["t"]["grid"], e["t"]["metrics"][m]))
        if values:
            ylabel = f"{split} {metric}".strip()
            out[("t", metric)] = metric_curve(grid, values, T_LABEL, ylabel, log_x=True)
    for key, ylabel in KAPPA_CURVES.items():
        grid, values = _on_grid(groups, lambda e, k=key: (e["kappa"]["kappa"], e["kappa"][k]))
        if values:
            x = np.where(np.asarray(grid) > 0, grid, np.nan)  # kappa = 0 (network only) is off a log axis
            out[("kappa", key)] = metric_curve(x, values, KAPPA_LABEL, ylabel, log_x=True)
    return out


def conformal_figure(
    frames: Mapping[str, np.ndarray],
    intervals: Mapping[str, np.ndarray],
    summary: Mapping[str, Any],
    levels: Sequence[float],
) -> Figure:
    """Rolling coverage (top) and half-width (bottom) along the drive, per level: the conformal interval
    and the raw MC (Gaussian) interval side by side; ticks on the top edge mark unbounded intervals.

    `frames`: target, mean, var, drive, time_s per frame; `intervals`: conformal_split's arrays (same order);
    `summary`: its metrics.json section (the tracker's name and window).
    """
    order = time_order(frames["drive"], frames["time_s"])
    drive, time_s = np.asarray(frames["drive"])[order], np.asarray(frames["time_s"])[order]
    x = np.arange(len(order))
    residual = np.abs(np.asarray(frames["target"]) - np.asarray(frames["mean"]))[order]
    sigma = np.sqrt(np.maximum(np.asarray(frames["var"]), 0.0))[order]
    fig, (top, bottom) = new_figure(8.0, 5.0, rows=2, sharex=True)
    window = float(summary["window_s"])
    for level, color in zip(levels, ("tab:blue", "tab:red", "tab:green"), strict=False):
        key = level_key(level)
        held = np.asarray(intervals[f"conformal_held_{key}"])[order].astype(float)
        width = np.asarray(intervals[f"conformal_half_width_{key}"])[order]
        mc_width = float(stats.norm.ppf(0.5 + level / 2)) * sigma
        for hits, ls, name in ((held, "-", summary["kind"]), (residual <= mc_width, ":", "MC")):
            rolling = window_coverage(np.asarray(hits, dtype=float), drive, time_s, window)
            top.plot(x, rolling, ls, color=color, lw=1, label=f"{name} {key}%")
        top.axhline(level, color=color, lw=0.6, alpha=0.5)
        bottom.plot(
            x,
            np.where(np.isfinite(width), width, np.nan),
            "-",
            color=color,
            lw=1,
            label=f"{summary['kind']} {key}%",
        )
        bottom.plot(x, mc_width, ":", color=color, lw=1, label=f"MC {key}%")
        unbounded = x[~np.isfinite(width)]
        if unbounded.size:  # at the top edge: an unbounded interval has no height to draw
            edge = np.full(unbounded.size, 0.98)
            bottom.plot(unbounded, edge, "|", color=color, transform=bottom.get_xaxis_transform())
    top.set_ylabel(f"coverage, last {window:g} s")
    top.set_ylim(-0.02, 1.02)
    bottom.set_ylabel("half-width (1/m)")
    bottom.set_xlabel("frame, in time order (drive by drive)")
    for ax in (top, bottom):
        _legend(ax, ncol=2)
    return fig
