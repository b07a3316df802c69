"""Verdicts of a paired design: the per-seed differences decide, the detectable difference is stated,
claims against a reference value are tested per group, and the MUE claim says which form it uses."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from planted import plant_sweep, write_job
from scipy import stats as sps

from bayesdrive.analysis import stats
from bayesdrive.analysis.claims import PAPER_CLAIMS, Claim
from bayesdrive.analysis.compare import compare

ACCURATE = Claim(
    "spatial is more accurate", "test/rmse", "lower", {"dropout": "spatial"}, {"dropout": "element"}
)
SCARCE = Claim(
    "variance grows where data are scarce", "scarcity/test/density_spearman", "lower", reference=0.0
)


def plant_pairs(root: Path, metric: str, spatial: Sequence[float], element: Sequence[float]) -> None:
    """Seed s of each arm; the element jobs come first and in reverse seed order (pairing is by seed)."""
    section, *path = metric.split("/")
    jobs = [("element", s, v) for s, v in reversed(list(enumerate(element)))]
    jobs += [("spatial", s, v) for s, v in enumerate(spatial)]
    for num, (kind, seed, value) in enumerate(jobs):
        node: object = float(value)
        for key in reversed(path):
            node = {key: node}
        write_job(root / str(num), [f"dropout={kind}", f"seed={seed}"], seed=seed, **{section: node})


def test_pairing_by_seed_finds_what_the_seed_spread_hides_from_welch(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    seed_effect = rng.normal(0.02, 0.004, 10)  # seed to seed, shared by both arms
    spatial = seed_effect - 0.001 + rng.normal(0.0, 0.0003, 10)
    plant_pairs(tmp_path, "test/rmse", spatial, seed_effect)
    comp = compare([tmp_path], metrics=["test/rmse"], claims=[ACCURATE])
    (v,) = comp.verdicts
    assert list(comp.groups) == ["dropout=element", "dropout=spatial"]  # the stored row is element vs spatial
    ref = sps.ttest_rel(spatial, seed_effect)
    assert v["verdict"] == "supported" and v["test"] == "paired t" and v["n_pairs"] == 10
    assert v["p_holm"] == v["paired_t_p_holm"] == pytest.approx(ref.pvalue)  # a family of one test
    assert v["welch_p_holm"] > 0.05  # unpaired, not significant
    d = spatial - seed_effect
    assert v["mean_diff"] == pytest.approx(d.mean()) and v["diff_ci_lo"] < d.mean() < v["diff_ci_hi"] < 0
    assert v["mde"] == pytest.approx(stats.mde_paired(d.std(ddof=1), 10))
    assert "10 paired by seed" in v["text"] and "decided by paired t: supported" in v["text"]


def test_not_supported_says_how_large_a_difference_was_ruled_out(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    spatial, element = rng.normal(1.0, 0.1, 6), rng.normal(1.0, 0.1, 6)
    plant_pairs(tmp_path, "test/rmse", spatial, element)
    comp = compare([tmp_path], metrics=["test/rmse", "test/nll"], claims=[ACCURATE])
    (v,) = comp.verdicts
    sd = np.std(spatial - element, ddof=1)
    assert v["verdict"] == "not supported by these data"
    assert v["family_size"] == 1  # test/nll has no values: no test, not in the family
    assert v["mde"] == pytest.approx(stats.mde_paired(sd, 6))
    assert v["mde_family"] == pytest.approx(stats.mde_paired(sd, 6, alpha=0.05))
    assert f"the design detects {v['mde']:.3g} with 80% power" in v["text"]


def test_a_claim_against_a_reference_is_tested_per_group_in_the_paired_family(tmp_path: Path) -> None:
    spatial = [-0.30, -0.25, -0.35, -0.28, -0.31]
    element = [-0.10, 0.05, -0.20, 0.10, -0.05]
    plant_pairs(tmp_path, "scarcity/test/density_spearman", spatial, element)
    comp = compare([tmp_path], metrics=[], claims=[SCARCE])
    by_group = {v["group_a"]: v for v in comp.verdicts}
    assert set(by_group) == {"dropout=spatial", "dropout=element"}
    one_sample = [t for t in comp.tests if t["group_b"] == "reference 0"]
    assert len(one_sample) == 2 and len(comp.tests) == 3  # and spatial vs element
    p_raw = [t["paired_t_p"] for t in comp.tests]
    spatial_p = sps.ttest_1samp(spatial, 0.0).pvalue
    assert by_group["dropout=spatial"]["p_holm"] == pytest.approx(stats.holm(p_raw)[p_raw.index(spatial_p)])
    assert by_group["dropout=spatial"]["p_holm"] == pytest.approx(min(1.0, 3 * spatial_p))  # the smallest
    assert by_group["dropout=spatial"]["verdict"] == "supported"
    assert by_group["dropout=spatial"]["test"] == "one-sample t"
    assert by_group["dropout=element"]["verdict"] == "not supported by these data"
    assert "against 0" in by_group["dropout=element"]["text"]


def test_paper_claims_judge_mue_on_its_median_with_the_mean_beside(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    plant_sweep(
        tmp_path,
        {
            "spatial": {"test/mue_median": rng.normal(100, 5, 5), "test/mue": rng.normal(1e4, 9e3, 5)},
            "element": {"test/mue_median": rng.normal(150, 5, 5), "test/mue": rng.normal(2e4, 9e3, 5)},
        },
    )
    comp = compare([tmp_path], metrics=[], claims=PAPER_CLAIMS)
    mue = next(v for v in comp.verdicts if v["metric"] == "test/mue_median")
    assert mue["verdict"] == "supported" and "Beside it, test/mue:" in mue["text"]
    assert "(not a verdict)" in mue["text"]
    ood = [v for v in comp.verdicts if v["metric"] == "ood/auroc_var"]
    assert [v["verdict"] for v in ood] == ["not tested", "not tested"]  # no holdout in this sweep
    assert "no completed job of the group records ood/auroc_var" in ood[0]["text"]


def test_duplicate_seeds_in_a_group_pair_with_nothing(tmp_path: Path) -> None:
    plant_pairs(tmp_path, "test/rmse", [1.0, 1.1, 1.2], [2.0, 2.1, 2.2])
    write_job(tmp_path / "9", ["dropout=spatial", "seed=0"], seed=0, test={"rmse": 1.05})
    row = compare([tmp_path], metrics=["test/rmse"], claims=[]).tests[0]
    assert row["n_pairs"] == 2 and row["n_a"] == 3 and row["n_b"] == 4
    assert math.isfinite(row["welch_p"])
