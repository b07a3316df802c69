"""The metric registry: every metric a split reports is registered, and the views name registered ones."""

import numpy as np
import pytest

from bayesdrive.analysis.claims import Claim
from bayesdrive.metrics import convergence_summary, split_metrics
from bayesdrive.metrics.registry import COMPARE, METRICS, SUMMARY, _view, label, metric, unit


def test_every_reported_metric_is_registered_with_a_direction() -> None:
    rng = np.random.default_rng(0)
    target = rng.normal(size=200)
    reported = set(split_metrics(target, target + rng.normal(size=200), np.full(200, 1.0)))
    reported |= {k for k in convergence_summary([1.0, 0.5, 0.4, 0.4], 1.0) if isinstance(k, str)}
    missing = reported - set(METRICS)
    assert not missing
    assert all(METRICS[k].better in ("lower", "higher", "nominal") for k in METRICS)


def test_every_metric_has_a_label_of_its_own() -> None:
    labels = [m.label for m in METRICS.values()]
    assert all(labels) and len(set(labels)) == len(labels)


def test_a_key_is_shown_by_its_split_label_and_unit() -> None:
    assert label("test/rmse") == "test RMSE (1/m)" and label("val/rmse", with_unit=False) == "validation RMSE"
    assert label("convergence/epochs_to_converge") == "epochs to converge (epochs)"
    assert label("ood/auroc_gmm") == "OOD AUROC of the GMM density"
    assert label("test/var_ratio") == "test/var_ratio"  # not registered: the key as given
    assert unit("scarcity/test/density_spearman") == "" and unit("test/mue") == "m"


def test_views_resolve_prefixed_keys_and_reject_unknown_names() -> None:
    # rho(variance, training-label density) < 0: more variance where labels are scarce, as the claim says
    assert metric("scarcity/test/density_spearman").better == "lower"
    assert SUMMARY[0] == "rmse" and "test/rmse" in COMPARE
    with pytest.raises(KeyError):
        _view("test/no_such_metric")


def test_a_claim_takes_its_direction_from_the_registry() -> None:
    assert Claim("lower error", "test/rmse").better == "lower"
    assert Claim("ranks", "test/spearman").better == "higher"
    assert Claim("explicit", "test/rmse", "higher").better == "higher"
