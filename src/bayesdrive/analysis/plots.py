"""Which figures a comparison gets, drawn from its jobs' records, predictions and evaluations.

Returns (file name, caption) per figure written; figures whose inputs the sweep lacks are skipped.
`verdict_figures` picks the few the verdicts rest on, which the report shows first.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from bayesdrive import figures
from bayesdrive.analysis.compare import Comparison
from bayesdrive.analysis.jobs import Job
from bayesdrive.metrics.registry import HEATMAP, label

MAX_GROUPS = 10  # overlay at most this many groups in one figure
KEEP_CONV, KEEP_FC = "dropout.keep_prob.conv", "dropout.keep_prob.fc"
SPLIT = "test"
# The figures the verdicts rest on, by file-name prefix, and how many of each the first screen shows: the
# loss curves (convergence, against predict-zero), variance against the label histogram (scarcity), and
# the novelty and conformal figures of sweeps that have them.
VERDICT_FIGURES = {"loss_curves": 1, "variance_": 2, "novelty": 1, "conformal": 1}


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)[:80]


class _Writer:
    def __init__(self, out: Path) -> None:
        self.out, self.written = out, []

    def save(self, fig: Figure, name: str, caption: str) -> None:
        fig.savefig(self.out / name, dpi=110)
        self.written.append((name, caption))


def _shown(comp: Comparison) -> dict[str, list[Job]]:
    return dict(list(comp.groups.items())[:MAX_GROUPS])


def _mean_curve(jobs: list[Job], kind: str, keys: tuple[str, ...]) -> dict[str, list[float]] | None:
    curves = [j.record.get("curves", {}).get(SPLIT, {}).get(kind) for j in jobs]
    curves = [c for c in curves if c]
    if not curves:
        return None
    return {keys[0]: curves[0][keys[0]]} | {
        k: np.mean([c[k] for c in curves], axis=0).tolist() for k in keys[1:]
    }


def _median_job(jobs: list[Job], metric: str = f"{SPLIT}/rmse") -> Job:
    ranked = sorted((j for j in jobs if math.isfinite(j.value(metric))), key=lambda j: j.value(metric))
    return ranked[len(ranked) // 2] if ranked else jobs[0]


def loss_figure(comp: Comparison, w: _Writer) -> None:
    groups = {
        g: {
            k: [j.record.get("convergence", {}).get(k) or [] for j in jobs]
            for k in ("train_loss", "val_loss")
        }
        for g, jobs in _shown(comp).items()
    }
    zero = [j.value("baselines/val/rmse_zero") ** 2 for jobs in _shown(comp).values() for j in jobs]
    zero = [z for z in zero if math.isfinite(z)]
    w.save(
        figures.loss_curves(
            groups,
            title="Loss: train (dashed), val; mean, 95% CI",
            zero_level=float(np.median(zero)) if zero else None,
        ),
        "loss_curves.png",
        "(a) Train and validation loss per epoch, mean and 95% CI band over seeds; dotted: the validation "
        "loss of predicting zero curvature (median over jobs).",
    )


def prediction_figures(comp: Comparison, w: _Writer) -> None:
    for i, (g, jobs) in enumerate(_shown(comp).items()):
        job = _median_job(jobs)
        path = job.path / "predictions" / f"{SPLIT}.npz"
        if not path.is_file():
            continue
        with np.load(path) as d:
            target, mean, var = d["target"], d["mean"], d["var"]
        who = f"{g}, seed {job.record.get('seed')} (median {SPLIT} RMSE of the group)"
        w.save(
            figures.prediction_bands(target, mean, var, title=f"Predictive mean: {g}"),
            f"prediction_bands_{i}.png",
            f"(b) Predictive mean against ground truth with +-0.5, 1, 1.5 sigma: {who}.",
        )
        w.save(
            figures.variance_histogram(target, var, title=f"Predictive variance: {g}"),
            f"variance_{i}.png",
            f"(c, d) Predictive variance against ground truth over its histogram: {who}.",
        )


def curve_figures(comp: Comparison, w: _Writer) -> None:
    shown = _shown(comp)
    rel = {
        g: c for g, jobs in shown.items() if (c := _mean_curve(jobs, "reliability", ("expected", "observed")))
    }
    if rel:
        w.save(
            figures.reliability_curve(rel, title=f"Reliability ({SPLIT}), mean over seeds"),
            "reliability.png",
            f"(e) Reliability curves on {SPLIT}, observed fraction averaged over seeds.",
        )
    keys = ("fraction_removed", "rmse_by_uncertainty", "rmse_oracle")
    spars = {g: c for g, jobs in shown.items() if (c := _mean_curve(jobs, "sparsification", keys))}
    if spars:
        w.save(
            figures.sparsification_curve(spars, title=f"Sparsification ({SPLIT}), mean over seeds"),
            "sparsification.png",
            f"(f) Sparsification curves on {SPLIT} (dotted: oracle), mean over seeds.",
        )


def evaluation_groups(comp: Comparison) -> dict[str, list[dict[str, Any]]]:
    """The evaluations' checkpoint entries by the group of the job each checkpoint was trained in."""
    out: dict[str, list[dict[str, Any]]] = {}
    for ev in comp.evaluations:
        g = comp.group_of(ev.get("job_dir"))
        if g is not None:
            out.setdefault(g, []).append(ev)
    return out


def evaluation_figures(comp: Comparison, w: _Writer) -> None:
    captions = {
        "t": "(g) {} against T from one draw per checkpoint (prefixes).",
        "kappa": "(g) Blended command {} against kappa, simulated human (kappa = 0 is off the log axis).",
    }
    for (curve, name), fig in figures.evaluation_curves(evaluation_groups(comp)).items():
        w.save(fig, f"{curve}_curve_{name}.png", captions[curve].format(label(name)))


def heatmap_figures(comp: Comparison, w: _Writer) -> None:
    names = set().union(*comp.factors.values()) if comp.factors else set()
    if not {KEEP_CONV, KEEP_FC} <= names:
        return
    rows = sorted({f[KEEP_CONV] for f in comp.factors.values()}, key=float)
    cols = sorted({f[KEEP_FC] for f in comp.factors.values()}, key=float)
    strata: dict[str, list[str]] = {}
    for g, f in comp.factors.items():
        rest = ", ".join(f"{k}={v}" for k, v in f.items() if k not in (KEEP_CONV, KEEP_FC))
        strata.setdefault(rest, []).append(g)
    for rest, members in strata.items():
        for metric in HEATMAP:
            grid = np.full((len(rows), len(cols)), np.nan)
            for g in members:
                f = comp.factors[g]
                grid[rows.index(f[KEEP_CONV]), cols.index(f[KEEP_FC])] = comp.summary[(g, metric)]["mean"]
            title = f"{label(metric)} {rest}".strip()
            w.save(
                figures.heatmap(grid, rows, cols, "keep_prob.conv", "keep_prob.fc", title=title),
                f"heatmap_{_slug(metric)}_{_slug(rest or 'all')}.png",
                f"(h) Mean {label(metric)} over the keep-probability grid{f' ({rest})' if rest else ''}.",
            )


def draw_all(comp: Comparison, out: Path) -> list[tuple[str, str]]:
    out.mkdir(parents=True, exist_ok=True)
    w = _Writer(out)
    if comp.groups:
        for draw in (loss_figure, prediction_figures, curve_figures, evaluation_figures, heatmap_figures):
            draw(comp, w)
    return w.written


def verdict_figures(written: list[tuple[str, str]]) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(the figures the verdicts rest on, in VERDICT_FIGURES order; every other figure, as drawn)."""
    first = [
        f
        for prefix, most in VERDICT_FIGURES.items()
        for f in [f for f in written if f[0].startswith(prefix)][:most]
    ]
    return first, [f for f in written if f not in first]
