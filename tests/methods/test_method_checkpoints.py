"""A method's checkpoint rebuilds its predictor (evaluate, drive, export read it); export refuses heads."""

import pytest
import torch

from bayesdrive.checkpoints import load_predictor
from bayesdrive.config import ConfigError, InputError
from bayesdrive.export import export_model
from bayesdrive.methods import Ensemble, Mixture
from bayesdrive.training import train

CASES = [
    (("method=mixture", "method.components=2"), Mixture),
    (("method=ensemble", "method.members=2"), Ensemble),
]


@pytest.mark.parametrize(("overrides", "kind"), CASES)
def test_a_checkpoint_rebuilds_its_method_and_network(make_config, tmp_path, overrides, kind) -> None:
    train(make_config("callbacks=model_checkpoint", *overrides))
    predictor = load_predictor(tmp_path / "checkpoints" / "last.ckpt")
    assert isinstance(predictor.method, kind)
    x = torch.zeros(3, *predictor.net.input_shape)
    assert predictor.outputs(x, samples=4).shape[:2] == (4, 3)
    mean, var = predictor.predict(x, samples=4)
    assert mean.shape == var.shape == (3,) and (var > 0).all()


def test_heads_are_not_exported_and_have_no_curvature_samples(make_config, tmp_path) -> None:
    train(make_config("callbacks=model_checkpoint", "method=gaussian_head"))
    predictor = load_predictor(tmp_path / "checkpoints" / "last.ckpt")
    with pytest.raises(
        ConfigError, match="export traces method=mc_dropout networks only, got method=gaussian_head"
    ):
        export_model(predictor)
    with pytest.raises(InputError, match="method=gaussian_head has no per-pass curvature samples"):
        predictor.samples(torch.zeros(1, *predictor.net.input_shape))
