import numpy as np
import pytest
import torch

from bayesdrive.errors import ConfigError
from bayesdrive.mc.sampling import mc_samples
from bayesdrive.metrics.recalibration import Recalibration, fit_tau_inv
from bayesdrive.models import SteeringNet
from bayesdrive.models.predictor import Predictor


def _net(kind: str = "element") -> SteeringNet:
    torch.manual_seed(0)
    return SteeringNet(
        input_shape=(3, 66, 100),
        conv_channels=(4, 4, 4, 4, 4),
        fc_widths=(16, 8),
        dropout_kind=kind,
        keep_prob_conv=0.8,
        keep_prob_fc=0.5,
    ).eval()


def test_masks_differ_across_the_t_copies_and_the_net_stays_in_eval_mode() -> None:
    net = _net()
    x = torch.randn(2, 3, 66, 100)
    s = mc_samples(net, x, samples=20, precision="fp32", channels_last=False)
    assert s.shape == (20, 2)
    assert len(torch.unique(s[:, 0])) > 15
    assert not net.training
    assert torch.equal(net(x), net(x)), "dropout must be off again after sampling"


def test_chunking_does_not_change_the_samples() -> None:
    net, x = _net(), torch.randn(3, 3, 66, 100)
    torch.manual_seed(1)
    a = mc_samples(net, x, samples=12, chunk=3 * 12, precision="fp32", channels_last=False)
    torch.manual_seed(1)
    b = mc_samples(net, x, samples=12, chunk=3 * 12, precision="fp32", channels_last=False)
    assert torch.equal(a, b)
    torch.manual_seed(1)
    c = mc_samples(net, x, samples=12, chunk=6, precision="fp32", channels_last=False)
    assert c.shape == a.shape and not torch.equal(a, c)  # other masks, same distribution (below)


@pytest.mark.parametrize("kind", ["element", "spatial", "gaussian"])
def test_batched_sampler_matches_separate_passes_in_distribution(kind: str) -> None:
    net, x = _net(kind), torch.randn(1, 3, 66, 100)
    torch.manual_seed(2)
    batched = mc_samples(net, x, samples=4000, chunk=1000, precision="fp32", channels_last=False)[
        :, 0
    ].numpy()
    net.train()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # 4000 tiny passes: one thread is several times faster on a busy machine
    try:
        with torch.no_grad():
            separate = np.array([net(x).item() for _ in range(4000)])
    finally:
        torch.set_num_threads(threads)
    se = np.sqrt(batched.var() / 4000 + separate.var() / 4000)
    assert abs(batched.mean() - separate.mean()) < 4 * se
    assert batched.std() == pytest.approx(separate.std(), rel=0.08)


def test_the_predictor_scales_to_1_per_m_and_adds_the_fitted_tau() -> None:
    net, x = _net(), torch.randn(2, 3, 66, 100)
    predictor = Predictor(net, torch.tensor(0.5), Recalibration("tau", tau_inv=0.25))
    torch.manual_seed(3)
    samples = predictor.outputs(x, 8) * 0.5
    torch.manual_seed(3)
    mean, var = predictor.predict(x, 8)
    assert samples.shape == (8, 2)
    np.testing.assert_allclose(mean, samples.double().mean(0).numpy(), rtol=1e-6)
    np.testing.assert_allclose(var, samples.double().var(0, unbiased=False).numpy() + 0.25, rtol=1e-5)


def test_fit_tau_recovers_the_missing_noise_variance() -> None:
    rng = np.random.default_rng(0)
    mean = rng.normal(size=20000)
    target = mean + rng.normal(scale=np.sqrt(0.3), size=mean.size)
    tau = fit_tau_inv(target, mean, np.full(mean.size, 0.1))
    assert tau == pytest.approx(0.2, rel=0.05)


def test_zero_samples_is_an_error_naming_the_key() -> None:
    with pytest.raises(ConfigError, match="^mc.samples must be >= 1, got 0$"):
        mc_samples(_net(), torch.randn(1, 3, 66, 100), samples=0, precision="fp32", channels_last=False)
