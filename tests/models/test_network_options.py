"""Spectral normalisation and residual shortcuts: distance-keeping features as one override each."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from bayesdrive.apps.train import train
from bayesdrive.errors import ConfigError
from bayesdrive.mc.sampling import declared_layers, mc_samples
from bayesdrive.models import SteeringNet
from bayesdrive.models.checkpoints import load_module


def _hidden(net: SteeringNet) -> list[nn.Module]:
    return [m for m in (*net.features, *net.head[:-1]) if isinstance(m, nn.Conv2d | nn.Linear)]


def test_spectral_norm_bounds_every_hidden_layer_at_its_coefficient() -> None:
    torch.manual_seed(0)
    net = SteeringNet(spectral_norm=2.0)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    for _ in range(5):  # training steps move the weights; each forward renews the power iteration
        opt.zero_grad()
        net(torch.rand(4, 3, 66, 200)).pow(2).mean().backward()
        opt.step()
    net.train()
    for _ in range(30):
        net(torch.rand(1, 3, 66, 200))
    for op in _hidden(net):
        sigma = torch.linalg.matrix_norm(op.weight.detach().flatten(1), ord=2).item()
        assert sigma == pytest.approx(2.0, rel=0.02)
    assert torch.linalg.matrix_norm(net.head[-1].weight.detach(), ord=2).item() != pytest.approx(
        2.0, rel=0.02
    )


def test_residual_shortcuts_land_on_each_layers_grid_and_sampling_runs_through_the_modules() -> None:
    torch.manual_seed(0)
    net = SteeringNet(residual=True, dropout_kind="element").eval()
    x = torch.rand(3, 3, 66, 200)
    assert net(x).shape == (3,) and declared_layers(net) is None
    passes = mc_samples(
        net, x, 6, chunk=18, precision="fp32", channels_last=False, algorithm="auto", compile=False
    )
    assert passes.shape == (6, 3) and passes.std(0).min() > 0  # dropout draws noise in the generic path
    plain = SteeringNet(residual=False)
    shortcut_params = sum(p.numel() for p in net.shortcuts.parameters())
    assert (
        sum(p.numel() for p in net.parameters())
        == sum(p.numel() for p in plain.parameters()) + shortcut_params
    )
    with pytest.raises(ConfigError, match="needs a network that declares its blocks"):
        mc_samples(
            net, x, 2, chunk=4, precision="fp32", channels_last=False, algorithm="batched", compile=False
        )


def test_a_ddu_style_run_trains_and_its_checkpoint_gives_the_same_network(make_config) -> None:
    overrides = ("model.net.spectral_norm=3", "model.net.residual=true", "callbacks=model_checkpoint")
    record = train(make_config(*overrides, "novelty=default"))  # DDU: the features the scores read
    assert record["status"] == "completed"
    module = load_module(record["checkpoint"])
    assert module.net.residual and module.net.spectral_norm == 3
    x = torch.rand(2, *module.net.input_shape)
    again = load_module(record["checkpoint"])
    torch.testing.assert_close(module.net(x), again.net(x))
    assert module.novelty is not None


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["model.net.spectral_norm=0"], "model.net.spectral_norm must be > 0 or null"),
        (
            ["method=ensemble", "model.net.residual=true"],
            "method=ensemble batches plain conv and linear layers",
        ),
    ],
)
def test_bad_network_options_are_one_line(make_config, overrides, message) -> None:
    with pytest.raises(ConfigError, match=message):
        train(make_config(*overrides))
