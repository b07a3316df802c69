"""The statistics of a comparison: per-group summaries, pairwise tests with Holm correction, verdicts.

The Holm family is every pairwise test of one kind (Welch, or Mann-Whitney) in the comparison: all
metrics times all pairs of groups, so a verdict's p_holm accounts for everything the report tested.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bayesdrive.analysis import stats
from bayesdrive.analysis.claims import PAPER_CLAIMS, Claim, verdicts
from bayesdrive.analysis.jobs import Job, group_label, groups, load_evaluations, load_jobs

METRICS = (
    "test/rmse",
    "test/nll",
    "test/mue",
    "test/calibration_error",
    "test/coverage_95",
    "test/spearman",
    "test/ause",
    "test/sharpness",
    "val/rmse",
    "convergence/epochs_to_converge",
    "convergence/best_val_loss",
    "convergence/val_loss_auc",
    "runtime_s",
)


@dataclass
class Comparison:
    dirs: list[Path]
    jobs: list[Job]
    groups: dict[str, list[Job]]
    factors: dict[str, dict[str, str]]
    metrics: list[str]
    summary: dict[tuple[str, str], dict[str, Any]]
    tests: list[dict[str, Any]]
    verdicts: list[dict[str, Any]]
    evaluations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def excluded(self) -> list[Job]:
        return [j for j in self.jobs if not j.ok]

    def group_of(self, job_dir: str | Path | None) -> str | None:
        path = Path(job_dir).resolve() if job_dir else None
        return next((g for g, jobs in self.groups.items() for j in jobs if j.path == path), None)


def pairwise(grouped: dict[str, list[Job]], metrics: Sequence[str]) -> list[dict[str, Any]]:
    """Welch and Mann-Whitney for every metric and pair of groups, Holm-corrected per test kind."""
    rows = []
    for metric in metrics:
        for ga, gb in itertools.combinations(grouped, 2):
            a = [j.value(metric) for j in grouped[ga]]
            b = [j.value(metric) for j in grouped[gb]]
            rows.append({"metric": metric, "group_a": ga, "group_b": gb} | stats.compare(a, b))
    for kind in ("welch", "mwu"):
        for row, p in zip(rows, stats.holm([r[f"{kind}_p"] for r in rows]), strict=True):
            row[f"{kind}_p_holm"] = p
    return rows


def compare(
    dirs: Sequence[str | Path],
    metrics: Sequence[str] = METRICS,
    claims: Sequence[Claim] = PAPER_CLAIMS,
    seed: int = 0,
) -> Comparison:
    jobs = load_jobs(dirs)
    grouped = groups(jobs)
    metrics = list(dict.fromkeys([*metrics, *(c.metric for c in claims)]))
    factors = {label: members[0].factors for label, members in grouped.items()}
    summary = {
        (g, m): stats.describe([j.value(m) for j in members], seed=seed)
        for g, members in grouped.items()
        for m in metrics
    }
    tests = pairwise(grouped, metrics)
    return Comparison(
        dirs=[Path(d) for d in dirs],
        jobs=jobs,
        groups=grouped,
        factors=factors,
        metrics=metrics,
        summary=summary,
        tests=tests,
        verdicts=verdicts(claims, factors, summary, tests),
        evaluations=load_evaluations(dirs),
    )


__all__ = ["METRICS", "Comparison", "compare", "group_label", "pairwise"]
