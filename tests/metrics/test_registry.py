"""The metric registry: every metric a split reports is registered, and the views name registered ones."""

import numpy as np
import pytest

from bayesdrive.analysis.claims import Claim
from bayesdrive.metrics import convergence_summary, split_metrics
from bayesdrive.metrics.registry import COMPARE, METRICS, SUMMARY, _view, metric


def test_every_reported_metric_is_registered_with_a_direction() -> None:
    rng = np.random.default_rng(0)
    target = rng.normal(size=200)
    reported = set(split_metrics(target, target + rng.normal(size=200), np.full(200, 1.0)))
    reported |= {k for k in convergence_summary([1.0, 0.5, 0.4, 0.4], 1.0) if isinstance(k, str)}
    missing = reported - set(METRICS)
    assert not missing
    assert all(METRICS[k].better in ("lower", "higher", "nominal") for k in METRICS)


def test_views_resolve_prefixed_keys_and_reject_unknown_names() -> None:
    assert metric("scarcity/test/density_spearman").better == "higher"
    assert SUMMARY[0] == "rmse" and "test/rmse" in COMPARE
    with pytest.raises(KeyError):
        _view("test/no_such_metric")


def test_a_claim_takes_its_direction_from_the_registry() -> None:
    assert Claim("lower error", "test/rmse").better == "lower"
    assert Claim("ranks", "test/spearman").better == "higher"
    assert Claim("explicit", "test/rmse", "higher").better == "higher"
