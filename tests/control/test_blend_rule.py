import math

import numpy as np
import pytest

from bayesdrive.control import ShareRule, blend, human_share
from bayesdrive.errors import ConfigError


def test_share_is_kappa_times_variance_clipped():
    var = np.array([0.0, 0.1, 0.5, 2.0, 10.0])
    np.testing.assert_allclose(human_share(var, 1.0), [0.0, 0.1, 0.5, 1.0, 1.0])
    np.testing.assert_allclose(human_share(var, 0.5), [0.0, 0.05, 0.25, 1.0, 1.0])


def test_sigma_and_smooth_variants():
    var = np.array([0.04, 0.25, 4.0])
    np.testing.assert_allclose(human_share(var, 2.0, "sigma"), [0.4, 1.0, 1.0])
    np.testing.assert_allclose(human_share(var, 1.0, "smooth"), 1.0 - np.exp(-var))
    assert np.all(human_share(var, 1.0, "smooth") < 1.0)


def test_baselines_zero_and_infinite_kappa():
    var = np.array([0.0, 1e-9, 5.0])
    np.testing.assert_array_equal(human_share(var, 0.0), 0.0)
    np.testing.assert_array_equal(human_share(var, math.inf, "smooth"), 1.0)


def test_blend_mixes_by_share():
    u = blend([1.0, 1.0, 1.0], [-1.0, -1.0, -1.0], [0.0, 0.25, 1.0], kappa=2.0)
    np.testing.assert_allclose(u, [1.0, 0.0, -1.0])


def test_rule_measures_variance_in_var_unit():
    rule = ShareRule(kappa=1.0, var_unit=4e-4)
    u, s = rule.blend(0.01, 0.03, 2e-4)
    assert s == pytest.approx(0.5)
    assert u == pytest.approx(0.02)
    assert (ShareRule(0.0).policy, ShareRule(math.inf).policy, ShareRule(1.0).policy) == (
        "network",
        "human",
        "shared",
    )


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"kappa": -1.0}, "control.kappa"),
        ({"kappa": 1.0, "mode": "cubic"}, "control.share"),
        ({"kappa": 1.0, "var_unit": 0.0}, "control.var_unit"),
    ],
)
def test_rule_rejects_bad_values_naming_the_key(kwargs, key):
    with pytest.raises(ConfigError, match=key):
        ShareRule(**kwargs)
