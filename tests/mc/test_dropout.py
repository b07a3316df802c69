import pytest
import torch

from bayesdrive.errors import ConfigError
from bayesdrive.mc.dropout import (
    BernoulliDropout,
    GaussianDropout,
    SpatialBernoulliDropout,
    SpatialGaussianDropout,
    bernoulli_mask,
    make_dropout,
    mc_dropout,
)


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


@pytest.mark.parametrize("keep", [0.5, 0.9])
def test_element_keep_rate_and_mean(keep: float) -> None:
    layer = BernoulliDropout(keep).train()
    out = layer(torch.ones(200, 64, 10, 10))
    kept = (out > 0).float().mean().item()
    assert kept == pytest.approx(keep, abs=0.005)
    assert out.mean().item() == pytest.approx(1.0, abs=0.01)
    assert torch.allclose(out[out > 0], torch.tensor(1 / keep))


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, 0.999])
def test_bernoulli_mask_rate_and_independent_quarters_of_each_draw(keep: float) -> None:
    n = 400_003  # the last 64-bit draw is partly used
    mask = bernoulli_mask(torch.Size((n,)), keep, torch.empty(0, dtype=torch.float64))  # the 16-bit path
    kept = mask > 0
    se = (keep * (1 - keep) / n) ** 0.5
    assert abs(kept.double().mean().item() - keep) < 5 * se
    assert torch.all(mask[kept] == 1 / keep)
    # elements 4i..4i+3 come from one 64-bit draw: all four kept must be as likely as for independent draws
    quads = kept[: n - 3].view(-1, 4).all(dim=1).double()
    quad_se = (keep**4 * (1 - keep**4) / quads.numel()) ** 0.5
    assert abs(quads.mean().item() - keep**4) < 5 * quad_se


def test_bernoulli_mask_takes_the_layout_of_the_activation() -> None:
    x = torch.randn(4, 24, 31, 98, dtype=torch.bfloat16)
    nhwc = x.contiguous(memory_format=torch.channels_last)
    torch.manual_seed(3)
    mask = bernoulli_mask(nhwc.shape, 0.9, nhwc)
    assert mask.is_contiguous(memory_format=torch.channels_last) and not mask.is_contiguous()
    assert mask.dtype == torch.bfloat16 and abs((mask > 0).double().mean().item() - 0.9) < 0.005
    torch.manual_seed(3)  # the same bits: the NCHW mask is the same draw, element for element
    nchw = bernoulli_mask(x.shape, 0.9, x)
    assert nchw.is_contiguous() and not torch.equal(mask, nchw)
    assert torch.equal(mask.permute(0, 2, 3, 1).flatten(), nchw.flatten())


@pytest.mark.parametrize("shape", [(7, 9), (70, 90)])  # below and above SMALL_MASK elements
def test_bernoulli_mask_keeps_everything_at_keep_one_and_follows_the_seed(shape: tuple[int, int]) -> None:
    size = torch.Size(shape)
    assert torch.equal(bernoulli_mask(size, 1.0, torch.empty(0)), torch.ones(shape))
    draws = []
    for _ in range(2):
        torch.manual_seed(5)
        draws.append(bernoulli_mask(size, 0.5, torch.empty(0)))
    assert torch.equal(*draws)
    assert 0 < (draws[0] > 0).sum() < size.numel()


def test_spatial_masks_are_constant_over_hw_and_vary_over_channels() -> None:
    layer = SpatialBernoulliDropout(0.5).train()
    out = layer(torch.ones(64, 32, 7, 9))
    flat = out.flatten(2)
    assert torch.all(flat.amax(-1) == flat.amin(-1)), "a feature map was partly dropped"
    per_channel = flat[..., 0]
    assert 0 < (per_channel > 0).float().mean() < 1
    assert (per_channel > 0).float().mean().item() == pytest.approx(0.5, abs=0.05)
    # different samples of the batch get different masks
    assert not torch.equal(per_channel[0], per_channel[1])


def test_spatial_on_fc_layers_is_element_wise() -> None:
    assert type(make_dropout("spatial", 0.5, spatial_input=False)) is BernoulliDropout
    assert type(make_dropout("gaussian_spatial", 0.5, spatial_input=False)) is GaussianDropout
    assert type(make_dropout("gaussian_spatial", 0.5, spatial_input=True)) is SpatialGaussianDropout


@pytest.mark.parametrize("keep", [0.5, 0.8])
def test_gaussian_noise_has_mean_one_and_variance_1_minus_p_over_p(keep: float) -> None:
    out = GaussianDropout(keep).train()(torch.ones(500_000))
    assert out.mean().item() == pytest.approx(1.0, abs=0.01)
    assert out.var().item() == pytest.approx((1 - keep) / keep, rel=0.02)


def test_gaussian_spatial_noise_is_shared_per_channel() -> None:
    out = SpatialGaussianDropout(0.5).train()(torch.ones(2000, 8, 3, 3)).flatten(2)
    assert torch.all(out.amax(-1) == out.amin(-1))
    assert out[..., 0].var().item() == pytest.approx(1.0, rel=0.05)


def test_eval_mode_is_identity_unless_mc_is_on() -> None:
    net = torch.nn.Sequential(torch.nn.Linear(4, 4), BernoulliDropout(0.5)).eval()
    x = torch.ones(1000, 4)
    assert torch.equal(net(x), net(x))
    with mc_dropout(net):
        assert not torch.equal(net(x), net(x))
        assert not net.training
    assert torch.equal(net(x), net(x))


def test_none_is_identity_and_bad_keep_prob_is_rejected() -> None:
    assert isinstance(make_dropout("none", 0.5, True), torch.nn.Identity)
    with pytest.raises(ConfigError, match=r"^dropout.keep_prob must be in \(0, 1\], got 0.0"):
        BernoulliDropout(0.0)
    with pytest.raises(ConfigError, match="^dropout.kind must be one of"):
        make_dropout("bogus", 0.5, True)
