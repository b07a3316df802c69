"""The paper's claims as testable statements and their plain-language verdicts.

A claim says that the groups selected by `a` beat those selected by `b` on one metric. It is checked in
every stratum where the two sides agree on all other swept factors, with the Holm-corrected Welch p
(Mann-Whitney where Welch is undefined), and says "supported", "contradicted" or "not supported".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from bayesdrive.config import ConfigError

ALPHA = 0.05


@dataclass(frozen=True)
class Claim:
    text: str
    metric: str
    better: str  # "lower" or "higher"
    a: dict[str, str] = field(default_factory=dict)
    b: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.better not in ("lower", "higher"):
            raise ConfigError(f"claim {self.text!r}: better must be lower or higher, got {self.better!r}")


SPATIAL, ELEMENT = {"dropout": "spatial"}, {"dropout": "element"}
PAPER_CLAIMS = (
    Claim(
        "spatial dropout converges faster than element-wise dropout",
        "convergence/epochs_to_converge",
        "lower",
        SPATIAL,
        ELEMENT,
    ),
    Claim(
        "spatial dropout converges faster (smaller area under the validation-loss curve)",
        "convergence/val_loss_auc",
        "lower",
        SPATIAL,
        ELEMENT,
    ),
    Claim(
        "spatial dropout reaches a lower validation loss",
        "convergence/best_val_loss",
        "lower",
        SPATIAL,
        ELEMENT,
    ),
    Claim("spatial dropout steers more accurately (test RMSE)", "test/rmse", "lower", SPATIAL, ELEMENT),
    Claim(
        "spatial dropout has a lower mean uncertainty error |y - E[y|x]| / Var[y|x] (paper: 1.74 vs 2.67)",
        "test/mue",
        "lower",
        SPATIAL,
        ELEMENT,
    ),
    Claim(
        "spatial dropout's uncertainty is better calibrated (test calibration error)",
        "test/calibration_error",
        "lower",
        SPATIAL,
        ELEMENT,
    ),
    Claim(
        "spatial dropout's uncertainty ranks the errors better (test Spearman)",
        "test/spearman",
        "higher",
        SPATIAL,
        ELEMENT,
    ),
)


def load_claims(path: str | Path) -> tuple[Claim, ...]:
    """Claims from a YAML list of {text, metric, better, a: {factor: value}, b: {...}}."""
    try:
        items = yaml.safe_load(Path(path).read_text()) or []
        return tuple(
            Claim(
                **{
                    **c,
                    "a": {k: str(v) for k, v in c["a"].items()},
                    "b": {k: str(v) for k, v in c["b"].items()},
                }
            )
            for c in items
        )
    except (OSError, TypeError, KeyError, AttributeError, yaml.YAMLError) as err:
        raise ConfigError(
            f"--claims {path}: expected a list of {{text, metric, better, a, b}}: {err}"
        ) from err


def _matches(factors: Mapping[str, str], side: Mapping[str, str]) -> bool:
    return all(factors.get(k) == v for k, v in side.items())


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
    describe(); `tests`: rows with metric, group_a, group_b and the corrected p-values."""
    by_pair = {(t["metric"], t["group_a"], t["group_b"]): t for t in tests}
    out = []
    for claim in claims:
        keys = set(claim.a) | set(claim.b)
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
            out.append(
                {
                    "claim": claim.text,
                    "metric": claim.metric,
                    "verdict": "not tested",
                    "text": f"{claim.text}: not tested, the sweep has no completed groups "
                    f"{_side(claim.a)} and {_side(claim.b)} to compare.",
                }
            )
        for ga, gb in pairs:
            out.append(_verdict(claim, ga, gb, factors[ga], keys, summary, by_pair, alpha))
    return out


def _side(side: Mapping[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in side.items()) or "all"


def _verdict(
    claim: Claim,
    ga: str,
    gb: str,
    fa: Mapping[str, str],
    keys: set[str],
    summary: Mapping[tuple[str, str], Mapping[str, Any]],
    by_pair: Mapping[tuple, Mapping[str, Any]],
    alpha: float,
) -> dict[str, Any]:
    sa, sb = summary[(ga, claim.metric)], summary[(gb, claim.metric)]
    test = by_pair.get((claim.metric, ga, gb))
    flipped = test is None
    test = test or by_pair[(claim.metric, gb, ga)]
    p, name = test["welch_p_holm"], "Welch"
    if not math.isfinite(p):
        p, name = test["mwu_p_holm"], "Mann-Whitney"
    p_less = test["p_a_less_b"]
    p_less = 1 - p_less if flipped and math.isfinite(p_less) else p_less
    stratum = ", ".join(f"{k}={v}" for k, v in fa.items() if k not in keys)
    if sa["n"] < 2 or sb["n"] < 2:
        verdict = "not testable (fewer than 2 completed seeds in a group)"
    elif not math.isfinite(p):
        verdict = "not testable (the metric is undefined or constant)"
    else:
        right_way = sa["mean"] < sb["mean"] if claim.better == "lower" else sa["mean"] > sb["mean"]
        if p < alpha:
            verdict = "supported" if right_way else "contradicted: the difference goes the other way"
        else:
            verdict = f"not supported by these data (difference not significant at alpha = {alpha:g})"
    text = (
        f"{claim.text}{f' [{stratum}]' if stratum else ''}: {claim.metric} "
        f"{_fmt(sa['mean'])} +- {_fmt(sa['std'])} vs {_fmt(sb['mean'])} +- {_fmt(sb['std'])} "
        f"(n = {sa['n']} vs {sb['n']}), p_holm = {_fmt(p)} ({name}), P(A < B) = {_fmt(p_less)}: {verdict}."
    )
    return {
        "claim": claim.text,
        "metric": claim.metric,
        "group_a": ga,
        "group_b": gb,
        "stratum": stratum,
        "p_holm": p,
        "test": name,
        "verdict": verdict.split(" (")[0].split(":")[0],
        "text": text,
    }
