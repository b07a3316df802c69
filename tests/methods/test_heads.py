"""Each head's loss against its closed form, and each predictive's variance split adding up."""

import pytest
import torch
import torch.nn.functional as F
from torch.distributions import Categorical, MixtureSameFamily, Normal, StudentT

from bayesdrive.methods import Evidential, GaussianHead, MCDropout, Mixture
from bayesdrive.methods.evidential import nig, nig_nll
from bayesdrive.methods.gaussian_head import LOG_VAR_MAX, log_variance

torch.manual_seed(0)
OUT = torch.randn(7, 12)  # raw outputs: 7 frames, up to 12 values
Y = torch.randn(7)


def test_mc_dropout_is_mse_and_the_passes_moments() -> None:
    method = MCDropout()
    assert method.loss(OUT[:, 0], Y) == F.mse_loss(OUT[:, 0], Y)
    passes = torch.randn(5, 7)
    p = method.predictive(passes, 2.0)
    torch.testing.assert_close(p.mean, (2 * passes).mean(0))
    torch.testing.assert_close(p.var, (2 * passes).var(0, unbiased=False))
    assert p.parts == {}


def test_gaussian_nll_matches_torch_and_beta_weights_by_the_variance() -> None:
    out = OUT[:, :2]
    var = log_variance(out[:, 1]).exp()
    expected = F.gaussian_nll_loss(out[:, 0], Y, var, full=True, eps=0.0)
    torch.testing.assert_close(GaussianHead().loss(out, Y), expected)
    per_frame = F.gaussian_nll_loss(out[:, 0], Y, var, full=True, eps=0.0, reduction="none")
    torch.testing.assert_close(GaussianHead(beta=0.5).loss(out, Y), (per_frame * var**0.5).mean())


def test_beta_nll_stops_the_weight_s_gradient() -> None:
    out = OUT[:, :2].clone().requires_grad_()
    GaussianHead(beta=1.0).loss(out, Y).backward()
    # d/d mean of var * (y - mu)^2 / (2 var) = -(y - mu): the variance no longer scales the mean's gradient
    torch.testing.assert_close(out.grad[:, 0], -(Y - out[:, 0].detach()) / len(Y))


def test_log_variance_has_a_smooth_ceiling_and_is_near_identity_inside() -> None:
    raw = torch.tensor([-3.0, 0.0, 2.0, 50.0], requires_grad=True)
    log_var = log_variance(raw)
    torch.testing.assert_close(log_var[:2], raw[:2], atol=0.02, rtol=0)
    assert log_var[-1] <= LOG_VAR_MAX and log_var[2] < 2.0
    log_var.sum().backward()
    assert (raw.grad > 0).all()  # no dead gradient at the ceiling's approach


def test_nig_nll_is_the_student_t_log_density() -> None:
    gamma, nu, alpha, beta = nig(OUT[:, :4])
    scale = torch.sqrt(beta * (1 + nu) / (nu * alpha))
    expected = -StudentT(2 * alpha, gamma, scale).log_prob(Y)
    torch.testing.assert_close(nig_nll(Y, gamma, nu, alpha, beta), expected)


def test_evidential_loss_adds_lam_times_the_regulariser() -> None:
    gamma, nu, alpha, beta = nig(OUT[:, :4])
    nll = nig_nll(Y, gamma, nu, alpha, beta).mean()
    reg = ((Y - gamma).abs() * (2 * nu + alpha)).mean()
    torch.testing.assert_close(Evidential(lam=0.3).loss(OUT[:, :4], Y), nll + 0.3 * reg)


def test_mixture_nll_matches_mixture_same_family() -> None:
    method = Mixture(components=4)
    logits, mean, log_var = OUT.split(4, dim=-1)
    dist = MixtureSameFamily(Categorical(logits=logits), Normal(mean, (0.5 * log_variance(log_var)).exp()))
    torch.testing.assert_close(method.loss(OUT, Y), -dist.log_prob(Y).mean())


def test_one_component_mixture_is_the_gaussian_head_with_or_without_beta() -> None:
    out = torch.stack([torch.zeros(7), OUT[:, 0], OUT[:, 1]], dim=-1)
    for beta in (0.0, 0.5):
        mixture, gaussian = Mixture(components=1, beta=beta), GaussianHead(beta=beta)
        torch.testing.assert_close(mixture.loss(out, Y), gaussian.loss(OUT[:, :2], Y))


@pytest.mark.parametrize("method", [GaussianHead(), Evidential(), Mixture(components=3)])
def test_variance_parts_add_up_to_the_total(method) -> None:
    out = torch.randn(6, 7, method.outputs)
    p = method.predictive(out, 0.1)
    torch.testing.assert_close(p.var, p.parts["aleatoric_var"] + p.parts["epistemic_var"])
    assert set(p.parts) == set(method.parts) and (p.var > 0).all()


def test_gaussian_head_parts_are_mean_variance_and_variance_of_means() -> None:
    out = torch.randn(6, 7, 2)
    p = GaussianHead().predictive(out, 0.1)
    torch.testing.assert_close(p.mean, (0.1 * out[..., 0]).mean(0))
    torch.testing.assert_close(p.parts["aleatoric_var"], (0.01 * log_variance(out[..., 1]).exp()).mean(0))
    torch.testing.assert_close(p.parts["epistemic_var"], (0.1 * out[..., 0]).var(0, unbiased=False))


def test_evidential_parts_are_the_nig_closed_forms() -> None:
    out = torch.randn(1, 7, 4)  # one pass: no spread of gamma
    gamma, nu, alpha, beta = nig(out[0])
    p = Evidential().predictive(out, 1.0)
    torch.testing.assert_close(p.parts["aleatoric_var"], beta / (alpha - 1))
    torch.testing.assert_close(p.parts["epistemic_var"], beta / (nu * (alpha - 1)))
    torch.testing.assert_close(p.mean, gamma)


def test_mixture_predictive_is_the_pooled_mixtures_moments() -> None:
    method = Mixture(components=2)
    out = torch.randn(5, 7, 6)
    p = method.predictive(out, 1.0)
    logits, mean, log_var = out.split(2, dim=-1)
    w = torch.softmax(logits, -1) / 5  # all T x K components
    pooled_mean = (w * mean).sum((0, 2))
    pooled_var = (w * (log_variance(log_var).exp() + mean**2)).sum((0, 2)) - pooled_mean**2
    torch.testing.assert_close(p.mean, pooled_mean)
    torch.testing.assert_close(p.var, pooled_var)


def test_mixture_reports_weight_spread_and_two_mode_frames() -> None:
    method = Mixture(components=3, threshold=0.3)
    big = 10.0
    one_heavy, two_heavy = torch.tensor([big, 0.0, 0.0]), torch.tensor([big, big, 0.0])
    logits = torch.stack([one_heavy, two_heavy, two_heavy]).expand(4, 3, 3)  # the same on every pass
    apart, together = torch.tensor([-3.0, 3.0, 0.0]), torch.tensor([0.0, 1.5, 0.0])  # unit variances
    means = torch.stack([apart, apart, together]).expand(4, 3, 3)
    out = torch.cat([logits, means, torch.zeros(4, 3, 3)], dim=-1)
    p = method.predictive(out, 1.0)
    # two heavy components 6 sigma apart: two modes; 1.5 sigma apart (< 1 + 1): one peak
    assert p.parts["multimodal_fraction"].tolist() == [0.0, 1.0, 0.0]
    assert p.parts["weight_spread"].abs().max() < 1e-6
    moving = out.clone()
    moving[::2, :, 0] = -big  # component 0 on and off over the passes
    assert (method.predictive(moving, 1.0).parts["weight_spread"] > 0.1).all()


def test_a_head_sizes_the_network_output() -> None:
    from bayesdrive.models import SteeringNet

    x = torch.zeros(3, 3, 66, 200)
    plain = SteeringNet()
    assert MCDropout().adapt(plain) is plain and plain(x).shape == (3,)
    assert Mixture(components=2).adapt(SteeringNet())(x).shape == (3, 6)
