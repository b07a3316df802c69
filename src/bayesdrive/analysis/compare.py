"""The statistics of a comparison: per-group summaries, pairwise tests with Holm correction, verdicts.

Each pair of groups is tested unpaired (Welch, Mann-Whitney) and paired by seed (paired t, Wilcoxon
signed-rank on the per-seed differences: seed s of both arms shares init, data order and augmentation).
Claims against a reference value (a one-sample claim) add a one-sample t and Wilcoxon test of the group
against it, in the paired columns. The Holm family is every test of one kind in the comparison: all
metrics times all pairs of groups (and the one-sample tests, for the paired kinds), so a verdict's
p_holm accounts for everything the report tested.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bayesdrive.analysis import stats
from bayesdrive.analysis.claims import (
    PAPER_CLAIMS,
    Claim,
    check_claims,
    claim_groups,
    reference_label,
    verdicts,
)
from bayesdrive.analysis.jobs import (
    Job,
    check_one_setting,
    group_label,
    groups,
    load_evaluations,
    load_jobs,
    sweep_progress,
)
from bayesdrive.metrics.registry import COMPARE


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
    sweeps: list[dict[str, Any]] = field(default_factory=list)  # planned and finished jobs per sweep dir
    claims: list[Claim] = field(default_factory=list)  # the claims the verdicts judge

    @property
    def excluded(self) -> list[Job]:
        return [j for j in self.jobs if not j.ok]

    def group_of(self, job_dir: str | Path | None) -> str | None:
        path = Path(job_dir).resolve() if job_dir else None
        return next((g for g, jobs in self.groups.items() for j in jobs if j.path == path), None)


def by_seed(jobs: Sequence[Job], metric: str) -> dict[int, float]:
    """Metric per seed; a seed that occurs twice in a group pairs with nothing."""
    seeds = [j.record.get("seed") for j in jobs]
    return {
        s: j.value(metric) for s, j in zip(seeds, jobs, strict=True) if s is not None and seeds.count(s) == 1
    }


def pair_row(metric: str, ga: str, a: Sequence[Job], gb: str, b: Sequence[Job], seed: int = 0) -> dict:
    sa, sb = by_seed(a, metric), by_seed(b, metric)
    common = sorted(set(sa) & set(sb))
    return (
        {"metric": metric, "group_a": ga, "group_b": gb}
        | stats.compare([j.value(metric) for j in a], [j.value(metric) for j in b])
        | stats.paired([sa[s] for s in common], [sb[s] for s in common], seed=seed)
    )


def reference_row(metric: str, group: str, jobs: Sequence[Job], value: float, seed: int = 0) -> dict:
    """A group against a fixed value: one-sample t and Wilcoxon of (metric - value) in the paired columns."""
    values = [j.value(metric) for j in jobs]
    row = {"metric": metric, "group_a": group, "group_b": reference_label(value)}
    return row | stats.compare(values, []) | stats.paired(values, [value] * len(values), seed=seed)


def with_holm(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Add `<kind>_p_holm` to every row, Holm-corrected over all rows per test kind."""
    for kind in stats.TEST_KINDS:
        for row, p in zip(rows, stats.holm([r[f"{kind}_p"] for r in rows]), strict=True):
            row[f"{kind}_p_holm"] = p
    return rows


def pair_rows(grouped: dict[str, list[Job]], metrics: Sequence[str], seed: int = 0) -> list[dict[str, Any]]:
    """Unpaired and paired tests for every metric and pair of groups (p-values not yet corrected)."""
    return [
        pair_row(metric, ga, grouped[ga], gb, grouped[gb], seed)
        for metric in metrics
        for ga, gb in itertools.combinations(grouped, 2)
    ]


def pairwise(grouped: dict[str, list[Job]], metrics: Sequence[str], seed: int = 0) -> list[dict[str, Any]]:
    """`pair_rows`, Holm-corrected per test kind."""
    return with_holm(pair_rows(grouped, metrics, seed))


def compare(
    dirs: Sequence[str | Path],
    metrics: Sequence[str] = COMPARE,
    claims: Sequence[Claim] = PAPER_CLAIMS,
    seed: int = 0,
    strict_claims: bool = False,
) -> Comparison:
    """`strict_claims`: a claim naming a factor value no job has is an error (claims the user wrote),
    instead of "not tested" (the default claims, which a sweep need not cover)."""
    jobs = load_jobs(dirs)
    grouped = groups(jobs)
    check_one_setting(grouped)
    if strict_claims:
        check_claims(claims, jobs)
    claim_metrics = [m for c in claims for m in (c.metric, c.beside) if m]
    metrics = [m for m in metrics if any(not math.isnan(j.value(m)) for j in jobs)]  # none reports it: out
    metrics = list(dict.fromkeys([*metrics, *claim_metrics]))
    factors = {label: members[0].factors for label, members in grouped.items()}
    summary = {
        (g, m): stats.describe([j.value(m) for j in members], seed=seed)
        for g, members in grouped.items()
        for m in metrics
    }
    references = {
        (c.metric, g, c.reference): reference_row(c.metric, g, grouped[g], c.reference, seed)
        for c in claims
        if c.reference is not None
        for g in claim_groups(c, factors)
    }
    tests = with_holm(pair_rows(grouped, metrics, seed) + list(references.values()))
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
        sweeps=sweep_progress(dirs, jobs),
        claims=list(claims),
    )


__all__ = ["Comparison", "compare", "group_label", "pairwise"]
