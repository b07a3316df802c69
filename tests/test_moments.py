import numpy as np
import torch

from bayesdrive.moments import mixture, moments


def test_moments_use_population_variance_for_tensors_and_arrays() -> None:
    s = torch.tensor([[1.0], [3.0]])
    mean, var = moments(s)
    assert mean.item() == 2.0 and var.item() == 1.0
    mean, var = moments(s.double().numpy())
    assert mean[0] == 2.0 and var[0] == 1.0


def test_each_type_keeps_its_own_librarys_reduction() -> None:
    x = np.random.default_rng(0).normal(size=(17, 300)) * 3 + 1
    for dtype in (np.float32, np.float64):
        a = x.astype(dtype)
        t = torch.from_numpy(a)
        assert np.array_equal(moments(a)[1], a.var(0)) and moments(a)[1].dtype == dtype
        assert torch.equal(moments(t)[1], t.var(0, unbiased=False))


def test_the_mixture_is_mean_of_means_and_both_variance_parts() -> None:
    means = np.array([[0.0, 1.0], [2.0, 1.0]])
    variances = np.array([[1.0, 0.5], [3.0, 0.5]])
    mean, aleatoric, epistemic = mixture(means, variances)
    np.testing.assert_array_equal(mean, [1.0, 1.0])
    np.testing.assert_array_equal(aleatoric, [2.0, 0.5])
    np.testing.assert_array_equal(epistemic, [1.0, 0.0])
    t_mean, t_aleatoric, t_epistemic = mixture(torch.from_numpy(means), torch.from_numpy(variances))
    assert torch.equal(t_mean + t_aleatoric + t_epistemic, torch.tensor([4.0, 1.5], dtype=torch.float64))
