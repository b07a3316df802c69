import math

import numpy as np
import pytest

from bayesdrive.control import ShareRule, human_share
from bayesdrive.control.recorded import kappa_rows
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
    u, s = ShareRule(kappa=2.0, var_unit=1.0).blend([1.0, 1.0, 1.0], [-1.0, -1.0, -1.0], [0.0, 0.25, 1.0])
    np.testing.assert_allclose(s, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(u, [1.0, 0.0, -1.0])


def test_rule_measures_variance_in_var_unit():
    rule = ShareRule(kappa=1.0, var_unit=4e-4)
    u, s = rule.blend(0.01, 0.03, 2e-4)
    assert s == pytest.approx(0.5)
    assert u == pytest.approx(0.02)
    assert tuple(ShareRule(k, var_unit=1.0).policy for k in (0.0, math.inf, 1.0)) == (
        "network",
        "human",
        "shared",
    )


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"kappa": -1.0, "var_unit": 1.0}, "control.kappa"),
        ({"kappa": 1.0, "var_unit": 1.0, "mode": "cubic"}, "control.share"),
        ({"kappa": 1.0, "var_unit": 0.0}, "control.var_unit"),
    ],
)
def test_rule_rejects_bad_values_naming_the_key(kwargs, key):
    with pytest.raises(ConfigError, match=f"^{key} must be"):
        ShareRule(**kwargs)


def test_rule_has_no_default_unit():
    """A forgotten var_unit is an error, not kappa silently in m^2."""
    with pytest.raises(TypeError, match="var_unit"):
        ShareRule(kappa=1.0)  # type: ignore[call-arg]
    with pytest.raises(TypeError, match="var_unit"):
        kappa_rows(np.zeros(2), np.zeros(2), np.ones(2), np.zeros(2), [1.0])  # type: ignore[call-arg]


def test_human_share_names_the_key():
    with pytest.raises(ConfigError, match="^control.share must be"):
        human_share([0.1], 1.0, "cubic")
