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
from bayesdrive.novelty.features import frame_statistics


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


def test_the_frame_statistics_are_the_frames_own() -> None:
    """Closed forms: a flat grey frame has no contrast, no edges, no detail, one histogram bin; a vertical
    stripe pattern of +-a has contrast a, edge energy a (half the pixel pairs differ by 2a), Laplacian 2a
    on average; darkening lowers the level and the contrast and fills the darkest bins."""
    flat = torch.full((1, 3, 8, 10), 0.1)
    f = frame_statistics(flat)[0]
    np.testing.assert_allclose(f[:3], 0.1, atol=1e-6)
    np.testing.assert_allclose(f[3:14], 0.0, atol=1e-6)  # std, gradient, Laplacian, saturation
    np.testing.assert_allclose(f[14:], np.eye(8)[4], atol=1e-6)  # 0.1 lies in the 5th of 8 bins on [-1, 1]
    a = 0.5
    stripes = a * (torch.arange(10) % 2 * 2 - 1).float().expand(1, 3, 8, 10)
    g = frame_statistics(stripes)[0]
    np.testing.assert_allclose(g[3:6], a, atol=1e-6)  # std
    np.testing.assert_allclose(g[6:9], a, atol=1e-6)  # (mean |dx| = 2a, mean |dy| = 0) / 2
    np.testing.assert_allclose(g[9:12], 4 * a, atol=1e-6)  # |2 neighbours of -s minus 2 s| = 4a
    rng = torch.Generator().manual_seed(0)
    frame = torch.rand(1, 3, 20, 30, generator=rng) * 2 - 1
    dark = (frame + 1) * 0.3 - 1  # a third of the exposure
    bright, dim = frame_statistics(frame)[0], frame_statistics(dark)[0]
    assert (dim[:3] < bright[:3]).all() and (dim[3:6] < bright[3:6]).all()
    assert dim[14:17].sum() > 0.9 > bright[14:17].sum()
    assert layer_features(SteeringNet(input_shape=(3, 66, 200)), torch.zeros(2, 3, 66, 200), ["frame"])[
        "frame"
    ].shape == (2, 22)


def test_an_ensemble_reads_every_members_features() -> None:
    net = EnsembleNet(SteeringNet(input_shape=(3, 66, 200)), members=3)
    feats = layer_features(net, torch.rand(2, 3, 66, 200), ["conv2", "fc4"])
    assert feats["conv2"].shape == (2, 2 * 36 * 3) and feats["fc4"].shape == (2, 10 * 3)


def test_a_layer_the_network_lacks_is_one_line_naming_the_key() -> None:
    net = SteeringNet(input_shape=(3, 66, 200))
    with pytest.raises(
        ConfigError, match=r"novelty.layers: 'fc9' is not a layer of SteeringNet \(it has frame, conv1"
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
