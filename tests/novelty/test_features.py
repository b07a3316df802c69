"""What the scores read: named layers, pooled pre-activations, the scorer in a training job end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from bayesdrive.apps.train import train
from bayesdrive.data.datamodule import build_datamodule
from bayesdrive.errors import ConfigError
from bayesdrive.mc.dropout import mc_dropout
from bayesdrive.methods.ensemble import EnsembleNet
from bayesdrive.models import SteeringNet
from bayesdrive.models.checkpoints import load_predictor
from bayesdrive.novelty import layer_features, tapped_layers


def test_layers_are_named_in_forward_order_and_read_before_the_relu() -> None:
    torch.manual_seed(0)
    net = SteeringNet(input_shape=(3, 66, 200), dropout_kind="element")
    assert list(tapped_layers(net)) == [
        "conv1",
        "conv2",
        "conv3",
        "conv4",
        "conv5",
        "fc1",
        "fc2",
        "fc3",
        "fc4",
    ]
    x = torch.rand(3, 3, 66, 200)
    feats = layer_features(net, x, ["conv1", "fc4"])
    pre = net.features[0](x)  # conv1's pre-activation: its maps' means and stds over positions
    np.testing.assert_allclose(feats["conv1"][:, :24], pre.mean((2, 3)).detach(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(
        feats["conv1"][:, 24:], pre.flatten(2).std(2, unbiased=False).detach(), rtol=1e-5, atol=1e-6
    )
    assert (feats["fc4"] < 0).any()  # pre-activation: the ReLU has not clipped it
    with mc_dropout(net):  # deterministic even while MC sampling is switched on
        again = layer_features(net, x, ["fc4"])
    torch.testing.assert_close(again["fc4"], feats["fc4"])
    assert net.training  # the module's mode is left as it was


def test_an_ensemble_reads_every_members_features() -> None:
    net = EnsembleNet(SteeringNet(input_shape=(3, 66, 200)), members=3)
    feats = layer_features(net, torch.rand(2, 3, 66, 200), ["conv2", "fc4"])
    assert feats["conv2"].shape == (2, 2 * 36 * 3) and feats["fc4"].shape == (2, 10 * 3)


def test_a_layer_the_network_lacks_is_one_line_naming_the_key() -> None:
    net = SteeringNet(input_shape=(3, 66, 200))
    with pytest.raises(
        ConfigError, match=r"novelty.layers: 'fc9' is not a layer of SteeringNet \(it has conv1"
    ):
        layer_features(net, torch.rand(1, 3, 66, 200), ["fc9"])


def test_a_training_job_fits_stores_and_reports_the_scores(make_config, tmp_path) -> None:
    cfg = make_config(
        "data=synthetic_conditions", "data.holdout={time:[night],weather:[fog]}",
        "callbacks=model_checkpoint", "data.source.frames_per_drive=24", "novelty.components=[1,2]",
    )  # fmt: skip
    record = train(cfg)
    for kind in ("mahalanobis", "gmm", "knn", "var", "var_two_sided"):
        assert 0.0 <= record["ood"][f"auroc_{kind}"] <= 1.0
        assert f"false_alarm_{kind}" in record["novelty"]["test"]
    assert record["novelty"]["fit"]["train_frames"] > 0
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["ood"]["auroc_gmm"] == record["ood"]["auroc_gmm"]
    test = np.load(tmp_path / "predictions" / "test.npz")
    assert {"novelty_gmm", "novelty_p_gmm", "novelty_p_var_two_sided"} <= set(test.files)
    # the checkpoint's scorer gives the training job's own numbers (float32 features: batch rounding)
    predictor = load_predictor(record["checkpoint"])
    assert predictor.novelty is not None
    datamodule = build_datamodule(cfg.data)
    frames, index = [], []
    for x, _, j in datamodule.eval_dataloader("test"):
        frames.append(x)
        index.append(j)
    columns = predictor.novelty_columns(torch.cat(frames))
    order = np.argsort(torch.cat(index).numpy())
    rows = np.argsort(test["index"])
    np.testing.assert_allclose(columns["novelty_gmm"][order], test["novelty_gmm"][rows], rtol=1e-4)
