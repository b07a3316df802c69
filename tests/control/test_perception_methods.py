"""The share rule reads the total predictive variance, or only the method's epistemic part."""

import numpy as np
import pytest
import torch

from bayesdrive.control.perception import NetworkPerception
from bayesdrive.errors import ConfigError
from bayesdrive.methods import Evidential
from bayesdrive.models import SteeringModule, SteeringNet


def _predictor(method=None):
    torch.manual_seed(0)
    module = SteeringModule(
        SteeringNet(),
        optimizer=torch.optim.SGD,
        mc={"samples": 3},
        method=method,
        dropout_warmup_steps=0,
        channels_last=False,
    )
    module.set_label_statistics(0.0, 0.02)
    return module.predictor


def test_epistemic_perception_reports_the_methods_epistemic_part() -> None:
    frames = np.random.default_rng(0).integers(0, 255, size=(4, 66, 200, 3), dtype=np.uint8)
    truth, conditions = np.zeros(4), ["clear"] * 4
    predictor = _predictor(Evidential())
    torch.manual_seed(1)
    mean_t, total = NetworkPerception(predictor, samples=3).predict(frames, truth, conditions)
    torch.manual_seed(1)
    mean_e, epistemic = NetworkPerception(predictor, samples=3, uncertainty="epistemic").predict(
        frames, truth, conditions
    )
    np.testing.assert_array_equal(mean_t, mean_e)
    assert np.all(epistemic > 0) and np.all(epistemic < total)


def test_epistemic_share_needs_a_method_with_that_part() -> None:
    with pytest.raises(
        ConfigError, match="control.uncertainty=epistemic needs a method .* got method=mc_dropout"
    ):
        NetworkPerception(_predictor(), samples=3, uncertainty="epistemic")
