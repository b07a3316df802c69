"""The paper's claims as testable statements and their plain-language verdicts.

A claim says that the groups selected by `a` beat those selected by `b` on one metric, or, with a
`reference` value, that each group selected by `a` beats that value. It is checked in every stratum where
the two sides agree on all other swept factors. The deciding test is the paired t test on the per-seed
differences when the arms share at least 2 seeds (Wilcoxon signed-rank where t is undefined), else
Welch (Mann-Whitney where Welch is undefined), always Holm-corrected; the verdict says "supported",
"contradicted" or "not supported", and beside it the smallest difference the design detects with 80%
power, so a "not supported" says how large an effect was ruled out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from bayesdrive.analysis import stats
from bayesdrive.errors import ConfigError
from bayesdrive.metrics.registry import METRICS, metric

if TYPE_CHECKING:
    from bayesdrive.analysis.jobs import Job

ALPHA = stats.ALPHA


@dataclass(frozen=True)
class Claim:
    text: str
    metric: str
    better: str = ""  # "lower" or "higher"; empty: the metric registry's direction
    a: dict[str, str] = field(default_factory=dict)
    b: dict[str, str] = field(default_factory=dict)
    reference: float | None = None  # a one-sample claim: each group of `a` against this value
    beside: str | None = None  # a second metric reported beside the verdict, e.g. another form of it
    short: str = ""  # the claim in a few words, for the claims table; empty: the text
    paper: str = ""  # the paper's own numbers, shown beside ours, e.g. "1.74 vs 2.67"
    paper_note: str = ""  # how the paper's numbers relate to ours (units, definition)

    def __post_init__(self) -> None:
        if not self.better and self.metric.rsplit("/", 1)[-1] in METRICS:
            object.__setattr__(self, "better", metric(self.metric).better)
        if self.better not in ("lower", "higher"):
            raise ConfigError(f"claim {self.text!r}: better must be lower or higher, got {self.better!r}")
        if self.reference is not None and self.b:
            raise ConfigError(f"claim {self.text!r}: a claim against a reference value has no side b")
        if not self.short:
            object.__setattr__(self, "short", self.text)


SPATIAL, ELEMENT = {"dropout": "spatial"}, {"dropout": "element"}
PAPER_CLAIMS = (
    Claim(
        "spatial dropout converges faster than element-wise dropout",
        "convergence/epochs_to_converge",
        "lower",
        SPATIAL,
        ELEMENT,
        short="spatial dropout converges faster",
    ),
    Claim(
        "spatial dropout converges faster (smaller area under the validation-loss curve)",
        "convergence/val_loss_auc",
        "lower",
        SPATIAL,
        ELEMENT,
        short="spatial dropout converges faster",
    ),
    Claim(
        "spatial dropout reaches a lower validation loss",
        "convergence/best_val_loss",
        "lower",
        SPATIAL,
        ELEMENT,
        short="spatial dropout reaches a lower validation loss",
    ),
    Claim(
        "spatial dropout steers more accurately (test RMSE)",
        "test/rmse",
        "lower",
        SPATIAL,
        ELEMENT,
        short="spatial dropout steers more accurately",
    ),
    Claim(
        "spatial dropout has a lower mean uncertainty error |y - E[y|x]| / Var[y|x] (paper: 1.74 vs 2.67), "
        "judged on its robust form, the median over frames (test/mue_median); the paper's mean over frames "
        "(test/mue), dominated by the frames with the smallest variance, is reported beside it",
        "test/mue_median",
        "lower",
        SPATIAL,
        ELEMENT,
        beside="test/mue",
        short="spatial dropout has a lower uncertainty error",
        paper="1.74 vs 2.67",
        paper_note="its mean over frames, on its own data and in its units: compare the direction",
    ),
    Claim(
        "spatial dropout's uncertainty is better calibrated (test calibration error)",
        "test/calibration_error",
        "lower",
        SPATIAL,
        ELEMENT,
        short="spatial dropout's uncertainty is better calibrated",
    ),
    Claim(
        "spatial dropout's uncertainty ranks the errors better (test Spearman)",
        "test/spearman",
        "higher",
        SPATIAL,
        ELEMENT,
        short="spatial dropout's uncertainty ranks the errors better",
    ),
    Claim(
        "uncertainty grows where training data is scarce: the test variance falls with the training-label "
        "density at the frame's label (Spearman < 0)",
        "scarcity/test/density_spearman",
        "lower",
        reference=0.0,
        short="uncertainty grows where training labels are scarce",
    ),
    Claim(
        "uncertainty grows where training data is scarce: the variance flags the frames of held-out "
        "conditions (OOD AUROC > 0.5; sweeps with data.holdout)",
        "ood/auroc_var",
        "higher",
        reference=0.5,
        short="the variance flags held-out conditions",
    ),
    Claim(
        "a distance-aware novelty score flags the frames of held-out conditions where the variance does "
        "not: the Gaussian-mixture density of the network's features (OOD AUROC > 0.5; docs/NOVELTY.md)",
        "ood/auroc_gmm",
        "higher",
        reference=0.5,
        short="the feature density flags held-out conditions",
    ),
)


def load_claims(path: str | Path) -> tuple[Claim, ...]:
    """Claims from a YAML list of {text, metric, better, a: {factor: value}, b: {...}} (or, instead of b,
    `reference: <value>`; optional `beside: <metric>`, `short: <a few words>`, `paper: <its numbers>`)."""
    try:
        items = yaml.safe_load(Path(path).read_text()) or []
        return tuple(
            Claim(
                **{
                    **c,
                    "a": {k: str(v) for k, v in c["a"].items()},
                    "b": {k: str(v) for k, v in (c.get("b") or {}).items()},
                }
            )
            for c in items
        )
    except (OSError, TypeError, KeyError, AttributeError, yaml.YAMLError) as err:
        raise ConfigError(
            f"--claims {path}: expected a list of {{text, metric, better, a, b or reference}}: {err}"
        ) from err


def check_claims(claims: Sequence[Claim], jobs: Sequence[Job]) -> None:
    """Every factor value a claim names must be one some job (of any status) was run with."""
    for claim in claims:
        for key, value in [*claim.a.items(), *claim.b.items()]:
            seen = sorted({j.overrides[key] for j in jobs if key in j.overrides})
            if value not in seen:
                has = f"the jobs have {key}={', '.join(seen)}" if seen else f"no job sets {key}"
                raise ConfigError(f"claim {claim.text!r} names {key}={value}, which no job has ({has})")


def _matches(factors: Mapping[str, str], side: Mapping[str, str]) -> bool:
    return all(factors.get(k) == v for k, v in side.items())


def claim_groups(claim: Claim, factors: Mapping[str, Mapping[str, str]]) -> list[str]:
    """The groups side `a` of a claim selects."""
    return [g for g, f in factors.items() if _matches(f, claim.a)]


def reference_label(value: float) -> str:
    """The `group_b` of a one-sample test row."""
    return f"reference {value:g}"


def _fmt(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.3g}"


def verdicts(
    claims: Sequence[Claim],
    factors: Mapping[str, Mapping[str, str]],
    summary: Mapping[tuple[str, str], Mapping[str, Any]],
    tests: Sequence[Mapping[str, Any]],
    alpha: float = ALPHA,
) -> list[dict[str, Any]]:
    """One verdict per claim and stratum. `factors`: group -> its factors; `summary[(group, metric)]`:
    describe(); `tests`: rows with metric, group_a, group_b, the test statistics and corrected p-values
    (one-sample rows have group_b = `reference <value>`)."""
    by_pair = {(t["metric"], t["group_a"], t["group_b"]): t for t in tests}
    family = {k: sum(math.isfinite(t[f"{k}_p"]) for t in tests) for k in stats.TEST_KINDS}
    out = []
    for claim in claims:
        keys = set(claim.a) | set(claim.b)
        if claim.reference is not None:
            pairs = [(g, reference_label(claim.reference)) for g in claim_groups(claim, factors)]
        else:
            pairs = [
                (ga, gb)
                for ga, fa in factors.items()
                for gb, fb in factors.items()
                if ga != gb
                and _matches(fa, claim.a)
                and _matches(fb, claim.b)
                and all(fa.get(k) == fb.get(k) for k in set(fa) | set(fb) if k not in keys)
            ]
        if not pairs:
            sides = (
                _side(claim.a) if claim.reference is not None else f"{_side(claim.a)} and {_side(claim.b)}"
            )
            out.append(
                {
                    "claim": claim.text,
                    "metric": claim.metric,
                    "verdict": "not tested",
                    "text": f"{claim.text}: not tested, the sweep has no completed groups {sides}.",
                }
            )
        for ga, gb in pairs:
            out.append(_verdict(claim, ga, gb, factors[ga], keys, summary, by_pair, family, alpha))
    return out


def _side(side: Mapping[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in side.items()) or "all"


def _oriented(by_pair: Mapping[tuple, Mapping[str, Any]], metric: str, ga: str, gb: str) -> dict[str, Any]:
    """The test row of (ga, gb) with differences and effect sizes as a - b, whichever way it was stored."""
    row = by_pair.get((metric, ga, gb))
    if row is not None:
        return dict(row)
    row = dict(by_pair[(metric, gb, ga)])
    lo, hi = row["diff_ci_lo"], row["diff_ci_hi"]
    p_less = row["p_a_less_b"]
    return row | {
        "mean_diff": -row["mean_diff"],
        "diff_ci_lo": -hi,
        "diff_ci_hi": -lo,
        "p_a_less_b": 1 - p_less if math.isfinite(p_less) else p_less,
    }


def deciding_test(row: Mapping[str, Any], one_sample: bool = False) -> tuple[str, str, float]:
    """(kind, name, p_holm) of the test a verdict rests on: paired when the arms share 2 or more seeds
    (and for a claim against a reference value, whose one-sample tests sit in the paired columns)."""
    if one_sample:
        order = (("paired_t", "one-sample t"), ("wilcoxon", "Wilcoxon"))
    elif row["n_pairs"] >= 2:
        order = (("paired_t", "paired t"), ("wilcoxon", "Wilcoxon"))
    else:
        order = (("welch", "Welch"), ("mwu", "Mann-Whitney"))
    for kind, name in order:
        if math.isfinite(row[f"{kind}_p_holm"]):
            return kind, name, row[f"{kind}_p_holm"]
    return order[0][0], order[0][1], math.nan


def detectable(
    row: Mapping[str, Any], kind: str, sa: Mapping[str, Any], sb: Mapping[str, Any], alpha: float
) -> float:
    """The difference the deciding design detects with 80% power at `alpha`, from the observed spread."""
    if kind in ("paired_t", "wilcoxon"):
        return stats.mde_paired(row["diff_sd"], row["n_pairs"], alpha)
    return stats.mde_welch(sa["std"], sa["n"], sb["std"], sb["n"], alpha)


def _verdict(
    claim: Claim,
    ga: str,
    gb: str,
    fa: Mapping[str, str],
    keys: set[str],
    summary: Mapping[tuple[str, str], Mapping[str, Any]],
    by_pair: Mapping[tuple, Mapping[str, Any]],
    family: Mapping[str, int],
    alpha: float,
) -> dict[str, Any]:
    one_sample = claim.reference is not None
    sa = summary[(ga, claim.metric)]
    sb = {"n": 0, "mean": claim.reference, "std": 0.0} if one_sample else summary[(gb, claim.metric)]
    row = _oriented(by_pair, claim.metric, ga, gb)
    kind, name, p = deciding_test(row, one_sample)
    m = max(family.get(kind, 0), 1)
    mde, mde_family = detectable(row, kind, sa, sb, alpha), detectable(row, kind, sa, sb, alpha / m)
    stratum = ", ".join(f"{k}={v}" for k, v in fa.items() if k not in keys)
    diff = row["mean_diff"] if kind in ("paired_t", "wilcoxon") else sa["mean"] - sb["mean"]
    if sa["n"] == 0 and (one_sample or sb["n"] == 0):
        verdict = f"not tested (no completed job of the group records {claim.metric})"
    elif sa["n"] < 2 or (not one_sample and sb["n"] < 2):
        verdict = "not testable (fewer than 2 completed seeds in a group)"
    elif not math.isfinite(p):
        verdict = "not testable (the metric is undefined or constant)"
    else:
        right_way = diff < 0 if claim.better == "lower" else diff > 0
        if p < alpha:
            verdict = "supported" if right_way else "contradicted: the difference goes the other way"
        else:
            verdict = (
                f"not supported by these data (difference not significant at alpha = {alpha:g}; the design "
                f"detects {_fmt(mde)} with 80% power, {_fmt(mde_family)} at the family's alpha/{m})"
            )
    p_names = (
        (("paired_t", "one-sample t"), ("wilcoxon", "Wilcoxon"))
        if one_sample
        else (("paired_t", "paired t"), ("wilcoxon", "Wilcoxon"), ("welch", "Welch"), ("mwu", "Mann-Whitney"))
    )
    p_text = ", ".join(f"{label} {_fmt(row[f'{k}_p_holm'])}" for k, label in p_names)
    if one_sample:
        sides = f"{_fmt(sa['mean'])} +- {_fmt(sa['std'])} (n = {sa['n']}) against {claim.reference:g}"
    else:
        sides = (
            f"{_fmt(sa['mean'])} +- {_fmt(sa['std'])} vs {_fmt(sb['mean'])} +- {_fmt(sb['std'])} "
            f"(n = {sa['n']} vs {sb['n']}, {row['n_pairs']} paired by seed)"
        )
    beside = _beside(claim, ga, gb, summary, by_pair)
    text = (
        f"{claim.text}{f' [{stratum}]' if stratum else ''}: {claim.metric} {sides}; difference "
        f"{_fmt(diff)} [95% CI {_fmt(row['diff_ci_lo'])}, {_fmt(row['diff_ci_hi'])}]; "
        f"p_holm: {p_text}; decided by {name}: {verdict}.{beside}"
    )
    if verdict.startswith("not tested"):  # nothing was measured: no numbers to show
        name, text = "-", f"{claim.text}{f' [{stratum}]' if stratum else ''}: {verdict}."
    return {
        "claim": claim.text,
        "metric": claim.metric,
        "group_a": ga,
        "group_b": gb,
        "stratum": stratum,
        "n_a": sa["n"],
        "n_b": sb["n"],
        "n_pairs": row["n_pairs"],
        "mean_diff": diff,
        "diff_ci_lo": row["diff_ci_lo"],
        "diff_ci_hi": row["diff_ci_hi"],
        "paired_t_p_holm": row["paired_t_p_holm"],
        "wilcoxon_p_holm": row["wilcoxon_p_holm"],
        "welch_p_holm": row["welch_p_holm"],
        "mwu_p_holm": row["mwu_p_holm"],
        "p_a_less_b": row["p_a_less_b"],
        "p_holm": p,
        "test": name,
        "mde": mde,
        "mde_family": mde_family,
        "family_size": m,
        "verdict": verdict.split(" (")[0].split(":")[0],
        "text": text,
    }


def _beside(
    claim: Claim,
    ga: str,
    gb: str,
    summary: Mapping[tuple[str, str], Mapping[str, Any]],
    by_pair: Mapping[tuple, Mapping[str, Any]],
) -> str:
    """The claim's `beside` metric in the same groups: values and p_holm, no verdict of its own."""
    tested = (claim.beside, ga, gb) in by_pair or (claim.beside, gb, ga) in by_pair
    if not claim.beside or claim.reference is not None or not tested:
        return ""
    sa, sb = summary[(ga, claim.beside)], summary[(gb, claim.beside)]
    row = _oriented(by_pair, claim.beside, ga, gb)
    kind, name, p = deciding_test(row)
    diff = row["mean_diff"] if kind in ("paired_t", "wilcoxon") else sa["mean"] - sb["mean"]
    return (
        f" Beside it, {claim.beside}: {_fmt(sa['mean'])} +- {_fmt(sa['std'])} vs {_fmt(sb['mean'])} +- "
        f"{_fmt(sb['std'])}, difference {_fmt(diff)} [95% CI {_fmt(row['diff_ci_lo'])}, "
        f"{_fmt(row['diff_ci_hi'])}], {name} p_holm = {_fmt(p)} (not a verdict)."
    )
