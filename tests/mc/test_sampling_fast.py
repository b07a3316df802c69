"""The fast MC samplers: same masks as the module's own dropout, factored conv2 exact, bf16 within bounds."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf
from torch import nn

from bayesdrive.config import validate
from bayesdrive.errors import ConfigError
from bayesdrive.mc.dropout import KINDS, mc_dropout, stochastic_layers
from bayesdrive.mc.sampling import forget_weights, mc_samples, resolve_algorithm
from bayesdrive.models import SteeringNet

SHAPE = (3, 53, 64)  # the smallest frame the 5-conv stack accepts, to keep the tests quick


def make_net(kind: str = "spatial", seed: int = 0) -> SteeringNet:
    torch.manual_seed(seed)
    return SteeringNet(input_shape=SHAPE, dropout_kind=kind, keep_prob_conv=0.8, keep_prob_fc=0.6).eval()


def frames(n: int) -> torch.Tensor:
    return torch.randn(n, *SHAPE, generator=torch.Generator().manual_seed(1))


def seeded(fn, seed: int = 7) -> torch.Tensor:
    torch.manual_seed(seed)
    return fn()


@pytest.mark.parametrize("kind", KINDS)
def test_layered_forward_equals_the_modules_own_dropout(kind: str) -> None:
    """Wrapped in a Sequential the net runs through its own modules; from one seed the draws coincide."""
    net, x = make_net(kind), frames(3)
    fast = seeded(lambda: mc_samples(net, x, 6, algorithm="batched", precision="fp32", channels_last=False))
    generic = seeded(lambda: mc_samples(nn.Sequential(net), x, 6, precision="fp32", channels_last=False))
    assert fast.shape == (6, 3) and fast.dtype == torch.float32
    torch.testing.assert_close(fast, generic, rtol=1e-5, atol=1e-6)
    if kind != "none":
        assert fast.std(0).min() > 0  # the passes differ


@pytest.mark.parametrize("kind", ["spatial", "gaussian_spatial", "none"])
@pytest.mark.parametrize("channels_last", [False, True])
def test_factored_conv2_equals_batched(kind: str, channels_last: bool) -> None:
    net, x = make_net(kind), frames(4)
    ref = seeded(
        lambda: mc_samples(net, x, 5, chunk=10, algorithm="batched", precision="fp32", channels_last=False)
    )
    fac = seeded(
        lambda: mc_samples(
            net, x, 5, chunk=10, algorithm="factored", channels_last=channels_last, precision="fp32"
        )
    )
    torch.testing.assert_close(fac, ref, rtol=1e-4, atol=1e-6)


def test_passes_split_when_T_exceeds_chunk() -> None:
    net, x = make_net(), frames(2)
    fac = seeded(
        lambda: mc_samples(net, x, 7, chunk=3, algorithm="factored", precision="fp32", channels_last=False)
    )
    generic = seeded(
        lambda: mc_samples(nn.Sequential(net), x, 7, chunk=3, precision="fp32", channels_last=False)
    )
    assert fac.shape == (7, 2)
    torch.testing.assert_close(fac, generic, rtol=1e-4, atol=1e-6)


def test_bf16_sigma_within_two_percent_of_fp32_with_the_same_masks() -> None:
    net, x = make_net(), frames(4)
    ref = seeded(lambda: mc_samples(net, x, 50, algorithm="batched", precision="fp32", channels_last=False))
    low = seeded(lambda: mc_samples(net, x, 50, algorithm="factored", precision="bf16", channels_last=True))
    assert not torch.equal(low, ref)  # it really ran in bf16
    rel = (low.std(0) - ref.std(0)).abs() / ref.std(0)
    assert rel.max() < 0.02


def test_cached_weights_follow_parameter_updates() -> None:
    """Linear weights are cached transposed even in fp32, so an in-place update must reach the sampler."""
    net, x = make_net(), frames(2)
    before = seeded(lambda: mc_samples(net, x, 4, precision="fp32", channels_last=False))
    with torch.no_grad():
        net.head[-1].bias.add_(1.0)
    after = seeded(lambda: mc_samples(net, x, 4, precision="fp32", channels_last=False))
    copy = make_net_like(net)
    fresh = seeded(lambda: mc_samples(copy, x, 4, precision="fp32", channels_last=False))
    torch.testing.assert_close(after, before + 1.0)
    torch.testing.assert_close(after, fresh)


def test_a_fused_optimiser_step_reaches_the_sampler_once_the_weights_are_forgotten() -> None:
    """torch's fused Adam updates parameters in place without bumping their version: the cache cannot
    see it, so training forgets the cast weights after every optimiser step (a step hook)."""
    net, x = make_net(), frames(2)
    seeded(lambda: mc_samples(net, x, 4, precision="bf16", channels_last=False))
    for p in net.parameters():
        p.grad = torch.ones_like(p)
    torch.optim.Adam(net.parameters(), lr=0.1, fused=True).step()
    fresh = seeded(lambda: mc_samples(make_net_like(net), x, 4, precision="bf16", channels_last=False))
    forget_weights(net)
    assert torch.equal(seeded(lambda: mc_samples(net, x, 4, precision="bf16", channels_last=False)), fresh)


def make_net_like(net: SteeringNet) -> SteeringNet:
    copy = make_net(seed=99)
    copy.load_state_dict(net.state_dict())
    return copy


def test_algorithm_resolution() -> None:
    assert resolve_algorithm("auto", make_net("spatial")) == "factored"
    assert resolve_algorithm("auto", make_net("element")) == "batched"
    assert resolve_algorithm("auto", nn.Sequential(make_net())) == "generic"
    with pytest.raises(ValueError, match="mc.algorithm=factored"):
        resolve_algorithm("factored", make_net("element"))
    with pytest.raises(ValueError, match="mc.algorithm"):
        resolve_algorithm("fastest", make_net())


class Undeclared(nn.Sequential):
    """A network that declares no blocks: only the generic path can sample it."""


@pytest.mark.parametrize("algorithm", ["batched", "factored"])
def test_an_explicit_algorithm_that_cannot_run_is_a_one_line_error(algorithm: str) -> None:
    with pytest.raises(ValueError, match=f"^mc.algorithm={algorithm} needs a network that declares its"):
        mc_samples(
            Undeclared(make_net()), frames(1), 2, algorithm=algorithm, precision="fp32", channels_last=False
        )


def test_auto_falls_back_to_the_generic_path_and_says_so_once(caplog) -> None:
    net = Undeclared(make_net())
    with caplog.at_level("INFO", logger="bayesdrive.mc.sampling"):
        for _ in range(3):
            assert mc_samples(net, frames(1), 2, precision="fp32", channels_last=False).shape == (2, 1)
    said = [r for r in caplog.records if "declares no blocks" in r.getMessage()]
    assert len(said) == 1 and "Undeclared" in said[0].getMessage()


def generic_reference(net: nn.Module, x: torch.Tensor, copies: int) -> torch.Tensor:
    """The generic path written out: the frames repeated through the module itself under bf16 autocast."""
    with torch.no_grad(), mc_dropout(net), torch.autocast("cpu", dtype=torch.bfloat16):
        out = net(x.repeat_interleave(copies, dim=0).contiguous(memory_format=torch.channels_last))
    return out.float().view(x.shape[0], copies).t()


def test_generic_path_runs_a_cast_copy_with_the_same_outputs_and_follows_the_net() -> None:
    """The bf16 channels_last copy gives the module's own outputs to the bit, and sees weight updates,
    train/eval mode and a dropout's keep probability changed after it was made."""
    net, x = Undeclared(make_net()), frames(2)
    fast = lambda: mc_samples(net, x, 4, precision="bf16", channels_last=True)  # noqa: E731
    assert torch.equal(seeded(fast), seeded(lambda: generic_reference(net, x, 4)))
    stochastic_layers(net)[0].keep_prob = 0.3  # settings, no tensor changed
    net.train()
    assert torch.equal(seeded(fast), seeded(lambda: generic_reference(net, x, 4)))
    with torch.no_grad():
        net[0].head[-1].bias.add_(1.0)
    assert torch.equal(seeded(fast), seeded(lambda: generic_reference(net, x, 4)))
    assert not any(p.dtype == torch.bfloat16 for p in net.parameters())  # the net itself is untouched


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        ({"mc": {"algorithm": "fastest"}}, "mc.algorithm"),
        ({"mc": {"algorithm": "factored"}, "dropout": {"kind": "element"}}, "mc.algorithm"),
    ],
)
def test_config_rejects_bad_algorithms(make_config, overrides: dict, key: str) -> None:
    cfg = make_config()
    cfg.merge_with(OmegaConf.create(overrides))
    with pytest.raises(ConfigError, match=key):
        validate(cfg)
