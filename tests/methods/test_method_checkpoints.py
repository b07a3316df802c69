"""A method's checkpoint rebuilds its predictor (evaluate, drive, export read it); evaluate takes every
method, export every one but the ensemble."""

import json

import pytest
import torch

from bayesdrive.apps import evaluate as evaluation
from bayesdrive.apps.export import export_model
from bayesdrive.errors import ConfigError
from bayesdrive.methods import Ensemble, Mixture
from bayesdrive.models.checkpoints import load_predictor
from conftest import compose_config

ENSEMBLE = ("method=ensemble", "method.members=2")
CASES = [(("method=mixture", "method.components=2"), Mixture), (ENSEMBLE, Ensemble)]


@pytest.mark.parametrize(("overrides", "kind"), CASES)
def test_a_checkpoint_rebuilds_its_method_and_network(trained, overrides, kind) -> None:
    predictor = load_predictor(trained(*overrides) / "checkpoints" / "last.ckpt")
    assert isinstance(predictor.method, kind)
    x = torch.zeros(3, *predictor.net.input_shape)
    assert predictor.outputs(x, samples=4).shape[:2] == (4, 3)
    mean, var = predictor.predict(x, samples=4)
    assert mean.shape == var.shape == (3,) and (var > 0).all()


def test_an_ensemble_is_not_exported(trained) -> None:
    predictor = load_predictor(trained(*ENSEMBLE) / "checkpoints" / "last.ckpt")
    with pytest.raises(ConfigError, match="^method=ensemble has no exportable forward"):
        export_model(predictor)


def evaluated(job, tmp_path, *overrides: str) -> dict:
    overrides = (f"ckpt={job}", "mc.cache=false", "mc.precision=fp32", *overrides)
    cfg = compose_config(overrides, tmp_path / "eval", "evaluate")
    (checkpoint,) = evaluation.evaluate(cfg)["checkpoints"]
    return checkpoint


def test_evaluate_takes_a_heads_predictive_over_the_t_prefixes(trained, tmp_path) -> None:
    """A noise head has a variance from one pass: its NLL exists at T = 1, where MC dropout's cannot."""
    job = trained("method=gaussian_head")
    record = evaluated(job, tmp_path, "mc.samples=4", "mc.block=2", "mc.t_grid=[1,2,4]")
    assert record["samples_drawn"] == 4 and record["t"]["grid"] == [1, 2, 4]
    nll = record["t"]["metrics"]["nll"]
    assert all(v is not None for v in nll) and len(set(nll)) == 3
    assert len(record["kappa"]["rmse"]) == len(record["kappa"]["kappa"])


def test_evaluate_of_a_deterministic_ensemble_is_the_training_test_pass(trained, tmp_path) -> None:
    """Without dropout one pass of the members is the whole predictive: evaluate.py repeats the test
    metrics training wrote, whatever T it is asked for."""
    job = trained(*ENSEMBLE, "dropout=none")
    record = json.loads((job / "metrics.json").read_text())
    evaluated_test = evaluated(job, tmp_path, "mc.samples=8")
    assert evaluated_test["samples_drawn"] == 1
    assert evaluated_test["t"]["metrics"]["rmse"][-1] == pytest.approx(record["test"]["rmse"], rel=1e-6)
