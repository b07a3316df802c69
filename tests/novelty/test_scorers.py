"""Novelty scorers against closed forms and scikit-learn; p-values; round trips; one-line errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy import stats
from sklearn.covariance import EmpiricalCovariance, LedoitWolf
from sklearn.mixture import GaussianMixture
from sklearn.neighbors import NearestNeighbors

from bayesdrive.errors import ConfigError
from bayesdrive.novelty import NoveltyConfig, NoveltyScorer, fit_novelty
from bayesdrive.novelty.scorer import p_value, variance_columns
from bayesdrive.novelty.scorers import GaussianMixtureDensity, Mahalanobis, NearestNeighbours


def test_mahalanobis_of_a_known_gaussian_is_its_quadratic_form() -> None:
    rng = np.random.default_rng(0)
    cov = np.array([[4.0, 1.0], [1.0, 1.0]])
    train = rng.multivariate_normal([1.0, -2.0], cov, size=200_000)
    scorer = Mahalanobis.fit(train, train[:0], shrinkage=False)
    x = np.array([[1.0, -2.0], [3.0, -2.0], [1.0, 0.0]])
    d = x - [1.0, -2.0]
    exact = np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d)
    np.testing.assert_allclose(scorer.distance(x), exact, rtol=0.02, atol=1e-3)
    # the same features: equal to scikit-learn's own estimators' distances to float tolerance
    np.testing.assert_allclose(scorer.distance(x), EmpiricalCovariance().fit(train).mahalanobis(x), rtol=1e-9)
    shrunk = Mahalanobis.fit(train[:500], train[:0])
    np.testing.assert_allclose(shrunk.distance(x), LedoitWolf().fit(train[:500]).mahalanobis(x), rtol=1e-9)


def test_knn_on_a_grid_is_the_kth_neighbours_distance() -> None:
    grid = np.array([[i, j] for i in range(5) for j in range(5)], dtype=np.float64)
    knn = NearestNeighbours.fit(grid, grid[:0], k=1)
    np.testing.assert_allclose(
        knn.kth_distance(np.array([[0.5, 0.0], [10.0, 4.0], [2.0, 2.0]])), [0.5, 6.0, 0.0]
    )
    # leave-one-out on the training frames: a grid point's nearest other point is 1 away
    np.testing.assert_allclose(np.exp(knn.train_score(grid)), 1.0, rtol=1e-9)
    knn4 = NearestNeighbours.fit(grid, grid[:0], k=4)
    ref = NearestNeighbors(n_neighbors=4).fit(grid).kneighbors(np.array([[2.2, 1.7], [-1.0, 7.0]]))[0][:, -1]
    np.testing.assert_allclose(knn4.kth_distance(np.array([[2.2, 1.7], [-1.0, 7.0]])), ref, rtol=1e-12)


def test_gmm_density_is_scikit_learns_and_its_size_is_chosen_on_validation() -> None:
    rng = np.random.default_rng(1)
    blobs = np.concatenate([rng.normal(-4, 1, (300, 2)), rng.normal(4, 1, (300, 2))])
    val = np.concatenate([rng.normal(-4, 1, (100, 2)), rng.normal(4, 1, (100, 2))])
    gmm = GaussianMixtureDensity.fit(blobs, val, components=[1, 2], seed=0)
    assert gmm.mixture.n_components == 2 and gmm.validation_ll[2] > gmm.validation_ll[1]
    ref = GaussianMixture(2, covariance_type="full", reg_covar=gmm.REG_COVAR, random_state=0).fit(blobs)
    x = rng.normal(0, 3, (7, 2))
    np.testing.assert_allclose(gmm.score(x), -ref.score_samples(x), rtol=1e-10)
    back = GaussianMixtureDensity.from_state(gmm.state())
    np.testing.assert_allclose(back.score(x), gmm.score(x), rtol=1e-12)


def _features(rng: np.random.Generator, n: int, shift: float = 0.0) -> dict[str, np.ndarray]:
    return {"conv1": rng.normal(shift, 1.0, (n, 6)), "fc4": rng.normal(shift, 1.0, (n, 3))}


def test_a_far_frame_scores_above_every_training_frame_and_survives_a_checkpoint(tmp_path) -> None:
    rng = np.random.default_rng(2)
    settings = NoveltyConfig(layers=["conv1", "fc4"], k=5, components=[1, 2])
    train, val = _features(rng, 300, 0.0), _features(rng, 100, 0.0)
    scorer, fit = fit_novelty(settings, train, val, seed=0)
    assert fit["train_frames"] == 300 and fit["bytes"] > 0
    far = {k: v[:1] + 8.0 for k, v in _features(rng, 1).items()}
    for kind, s in scorer.score(far).items():
        assert s[0] > scorer.score(train)[kind].max(), kind
        assert scorer.p_value(kind, s)[0] == pytest.approx(1 / 101)
    torch.save({"novelty": scorer.state()}, tmp_path / "s.pt")
    back = NoveltyScorer.from_state(torch.load(tmp_path / "s.pt", weights_only=True)["novelty"])
    probe = _features(rng, 20, 0.5)
    for kind, s in scorer.columns(probe).items():
        np.testing.assert_array_equal(back.columns(probe)[kind], s)


def test_p_values_are_uniform_on_exchangeable_frames() -> None:
    """Over fresh draws of 99 reference frames and one test frame, p is uniform on {1/100, ..., 1}."""
    rng = np.random.default_rng(3)
    draws = rng.normal(size=(10_000, 100))
    p = np.array([p_value(row[:99], row[99:])[0] for row in draws])
    counts = np.bincount(np.rint(p * 100).astype(int) - 1, minlength=100)
    assert stats.chisquare(counts).pvalue > 0.001
    assert np.mean(p <= 0.05) <= 0.05 + 3 * np.sqrt(0.05 * 0.95 / len(p))  # the false-alarm bound
    reference = draws[0]
    assert p_value(reference, [reference.max() + 1])[0] == pytest.approx(1 / 101)
    assert p_value(reference, [reference.min() - 1])[0] == 1.0


def test_the_variance_reads_one_and_two_sided() -> None:
    val = np.linspace(1.0, 2.0, 99)
    cols = variance_columns(val, np.array([0.1, 1.5, 9.0]))
    assert cols["novelty_p_var"][2] == pytest.approx(1 / 100) and cols["novelty_p_var"][0] == 1.0
    two = cols["novelty_p_var_two_sided"]
    assert two[0] == pytest.approx(two[2]) and two[0] < 0.05 < two[1]  # too low is as unfamiliar as too high


@pytest.mark.parametrize(
    ("settings", "train", "message"),
    [
        (dict(k=50), 20, "novelty.k must be in [1, 19]"),
        (
            dict(shrinkage=False, scores=["mahalanobis"]),
            4,
            "novelty.shrinkage=false: the covariance of conv1",
        ),
    ],
)
def test_bad_settings_are_one_line_naming_the_key(settings, train, message) -> None:
    rng = np.random.default_rng(4)
    cfg = NoveltyConfig(layers=["conv1", "fc4"], **settings)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        fit_novelty(cfg, _features(rng, train), _features(rng, 10))


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (dict(scores=["mahalanobis", "density"]), "novelty.scores must be a list of mahalanobis, gmm, knn"),
        (dict(delta=1.5), "novelty.delta must be in"),
        (dict(k=0), "novelty.k must be >= 1"),
    ],
)
def test_schema_checks(settings, message) -> None:
    with pytest.raises(ConfigError, match=message):
        NoveltyConfig(**settings)
