"""The batched ensemble: each member is its own network, trained by its own loss, in one computation."""

import copy

import pytest
import torch
from torch import nn

from bayesdrive.errors import ConfigError
from bayesdrive.methods import Ensemble, EnsembleNet, GaussianHead, MCDropout
from bayesdrive.methods.gaussian_head import log_variance
from bayesdrive.models import SteeringNet

SHAPE = (3, 40, 80)
SMALL = {"input_shape": SHAPE, "conv_channels": (4, 6, 8), "conv_strides": (2, 1, 2), "fc_widths": (16, 8)}


def _member(ensemble: EnsembleNet, template: SteeringNet, m: int) -> SteeringNet:
    """Member m of the batched ensemble as a standalone SteeringNet."""
    net = copy.deepcopy(template)
    convs = [c for c in ensemble.features if isinstance(c, nn.Conv2d)]
    fcs = [f for f in ensemble.head if not isinstance(f, nn.ReLU | nn.Identity) and hasattr(f, "weight")]
    with torch.no_grad():
        for own, wide in zip([c for c in net.features if isinstance(c, nn.Conv2d)], convs, strict=True):
            n = own.out_channels
            own.weight.copy_(wide.weight[m * n : (m + 1) * n])
            own.bias.copy_(wide.bias[m * n : (m + 1) * n])
        for own, wide in zip([f for f in net.head if isinstance(f, nn.Linear)], fcs, strict=True):
            own.weight.copy_(wide.weight[m].t())
            own.bias.copy_(wide.bias[m, 0])
    return net


def test_each_member_computes_its_own_network_and_members_differ() -> None:
    torch.manual_seed(0)
    template = SteeringNet(dropout_kind="none", **SMALL)
    ensemble = EnsembleNet(copy.deepcopy(template), 3)
    x = torch.randn(5, *SHAPE)
    out = ensemble(x)
    assert out.shape == (5, 3)
    for m in range(3):
        torch.testing.assert_close(out[:, m], _member(ensemble, template, m)(x), rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(out[:, 0], template(x), rtol=1e-5, atol=1e-5)  # member 0 keeps the init
    assert not torch.allclose(out[:, 0], out[:, 1])


def test_members_run_as_one_batched_network() -> None:
    ensemble = EnsembleNet(SteeringNet(dropout_kind="none", **SMALL), 5)
    convs = [c for c in ensemble.features if isinstance(c, nn.Conv2d)]
    assert len(convs) == 3 and [c.groups for c in convs] == [1, 5, 5]
    assert convs[0].out_channels == 5 * 4


def test_ensemble_loss_gives_each_member_its_own_gradient() -> None:
    torch.manual_seed(1)
    template = SteeringNet(dropout_kind="none", **SMALL)
    method = Ensemble(members=2)
    ensemble = method.adapt(copy.deepcopy(template))
    x, y = torch.randn(4, *SHAPE), torch.randn(4)
    method.loss(ensemble(x), y).backward()
    member = _member(ensemble, template, 1)
    MCDropout().loss(member(x), y).backward()
    wide = ensemble.head[-1].weight.grad[1].t()
    torch.testing.assert_close(wide, member.head[-1].weight.grad, rtol=1e-4, atol=1e-6)


def test_pooled_predictive_is_the_members_mixture() -> None:
    out = torch.randn(3, 7, 5)  # T passes, frames, members
    p = Ensemble(members=5).predictive(out, 2.0)
    pooled = 2.0 * out.permute(2, 0, 1).reshape(15, 7)
    torch.testing.assert_close(p.mean, pooled.mean(0))
    torch.testing.assert_close(p.var, pooled.var(0, unbiased=False))


def test_noise_head_members_add_their_mean_variance() -> None:
    out = torch.randn(1, 7, 4, 2)  # one pass, 4 members, (mean, log-variance)
    p = Ensemble(members=4, head=GaussianHead()).predictive(out, 1.0)
    means, variances = out[0, :, :, 0], log_variance(out[0, :, :, 1]).exp()
    torch.testing.assert_close(p.mean, means.mean(1))
    torch.testing.assert_close(p.var, means.var(1, unbiased=False) + variances.mean(1))
    torch.testing.assert_close(p.parts["aleatoric_var"], variances.mean(1))


def test_ensemble_of_gaussian_members_has_two_outputs_per_member() -> None:
    method = Ensemble(members=3, head=GaussianHead())
    assert method.adapt(SteeringNet(**SMALL))(torch.randn(2, *SHAPE)).shape == (2, 3, 2)


def test_one_member_is_not_an_ensemble() -> None:
    with pytest.raises(ConfigError, match=r"method.members must be >= 2"):
        Ensemble(members=1)
