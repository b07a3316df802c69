import numpy as np
import pytest

from bayesdrive.metrics.scarcity import label_density, scarcity_summary


def test_density_is_the_training_histogram_at_each_label() -> None:
    train = np.array([0.0, 0.0, 0.0, 1.0])  # 2 bins over [0, 1]: 3 and 1 labels, width 0.5
    density = label_density(train, np.array([0.25, 0.9, 1.0, -0.1, 2.0]), bins=2)
    assert density == pytest.approx([1.5, 0.5, 0.5, 0.0, 0.0])  # outside the training range: 0


def test_variance_that_grows_where_labels_are_scarce_correlates_negatively() -> None:
    rng = np.random.default_rng(0)
    train = rng.normal(0.0, 0.01, 2000)  # most frames near straight, few sharp curves
    target = np.linspace(-0.03, 0.03, 61)
    var = 1e-6 + target**2  # larger in the sharp curves, where the density is low
    s = scarcity_summary(train, {"target": target, "var": var})
    assert s["density_spearman"] < -0.9 and s["var_ratio"] > 10 and s["n"] == 61
    flipped = scarcity_summary(train, {"target": target, "var": 1.0 / var})
    assert flipped["density_spearman"] == pytest.approx(-s["density_spearman"])


def test_degenerate_variance_or_density_gives_none() -> None:
    train = np.array([0.0, 0.5, 1.0])
    none = {"density_spearman": None, "var_ratio": None}
    assert (
        scarcity_summary(train, {"target": np.array([0.1, 0.5, 0.9]), "var": np.zeros(3)}).items()
        >= none.items()
    )
    one_label = {"target": np.full(4, 0.2), "var": np.array([1.0, 2.0, 3.0, 4.0])}
    assert scarcity_summary(train, one_label)["density_spearman"] is None
