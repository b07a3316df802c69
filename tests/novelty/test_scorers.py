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
    # a grid point's nearest other point is 1 away: the 2nd nearest counting itself
    np.testing.assert_allclose(knn.kth_distance(grid, 2), 1.0, rtol=1e-9)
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
    # one component: the depth above the density's floor is the squared Mahalanobis distance to its mean
    one = GaussianMixtureDensity.fit(blobs, val, components=[1], seed=0)
    d = x - one.mixture.means_[0]
    exact = np.einsum("ij,jk,ik->i", d, np.linalg.inv(one.mixture.covariances_[0]), d)
    np.testing.assert_allclose(one.depth(x), exact, rtol=1e-8)
    assert np.all(gmm.depth(x) >= 0)


def _features(rng: np.random.Generator, n: int, shift: float = 0.0) -> dict[str, np.ndarray]:
    return {"conv1": rng.normal(shift, 1.0, (n, 6)), "fc4": rng.normal(shift, 1.0, (n, 3))}


def test_a_far_frame_scores_above_every_training_frame_and_survives_a_checkpoint(tmp_path) -> None:
    rng = np.random.default_rng(2)
    settings = NoveltyConfig(layers=["conv1", "fc4"], k=5, components=[1, 2])
    train, val = _features(rng, 300, 0.0), _features(rng, 100, 0.0)
    scorer, fit = fit_novelty(settings, train, val, seed=0)
    assert fit["train_frames"] == 300 and fit["bytes"] > 0
    assert fit["calibration_frames"] == 100 + 300  # validation, and every training frame out of fold
    far = {k: v[:1] + 8.0 for k, v in _features(rng, 1).items()}
    for kind, s in scorer.score(far).items():
        assert s[0] > scorer.score(train)[kind].max(), kind
        assert scorer.p_value(kind, s)[0] == pytest.approx(1 / 401)
    torch.save({"novelty": scorer.state()}, tmp_path / "s.pt")
    back = NoveltyScorer.from_state(torch.load(tmp_path / "s.pt", weights_only=True)["novelty"])
    probe = _features(rng, 20, 0.5)
    for kind, s in scorer.columns(probe).items():
        np.testing.assert_array_equal(back.columns(probe)[kind], s)


def _gaussian_layers(rng: np.random.Generator, n: int, dims: dict[str, int]) -> dict[str, np.ndarray]:
    return {name: rng.normal(size=(n, d)) for name, d in dims.items()}


def test_the_centre_of_a_high_dimensional_gaussian_is_flagged_two_sided_only() -> None:
    """In 50 dimensions familiar frames lie near sqrt(50) from the centre; a frame at the centre is as
    atypical as one far out, though its distance is the smallest and its density the highest."""
    rng = np.random.default_rng(5)
    dims = {"conv5": 50}
    train, val = _gaussian_layers(rng, 1000, dims), _gaussian_layers(rng, 200, dims)
    centre = {"conv5": np.zeros((1, 50))}
    for reading, flagged in (("two_sided", True), ("one_sided", False)):
        settings = NoveltyConfig(scores=["mahalanobis", "gmm"], layers=["conv5"], reading=reading,
                                 components=[1], folds=2, fold_frames=100)  # fmt: skip
        scorer, fit = fit_novelty(settings, train, val, seed=0)
        for kind, p in scorer.columns(centre).items():
            if kind.startswith("novelty_p_"):
                assert bool(p[0] <= 0.05) == flagged, (reading, kind, p[0])
        if flagged:
            smallest = 1 / (fit["calibration_frames"] + 1)
            assert scorer.columns(centre)["novelty_p_gmm"][0] == pytest.approx(smallest)


def test_one_changed_layer_is_not_averaged_out_by_the_maximum() -> None:
    """Six layers unchanged, one shifted by 5 sd: the maximum flags the frames, the mean dilutes them."""
    rng = np.random.default_rng(6)
    dims = {f"conv{i}": 4 for i in range(1, 7)} | {"frame": 4}
    train, val = _gaussian_layers(rng, 1000, dims), _gaussian_layers(rng, 400, dims)
    test = _gaussian_layers(rng, 200, dims)
    test["frame"] = test["frame"] + np.array([5.0, 0, 0, 0])
    rates = {}
    for combine in ("max", "mean"):
        settings = NoveltyConfig(scores=["mahalanobis"], layers=list(dims), combine=combine)
        scorer, _ = fit_novelty(settings, train, val, seed=0)
        rates[combine] = float(np.mean(scorer.columns(test)["novelty_p_mahalanobis"] <= 0.05))
    assert rates["max"] > 0.9 and rates["mean"] < rates["max"] - 0.3, rates


@pytest.mark.slow
def test_the_combined_p_value_is_valid_on_exchangeable_frames() -> None:
    """Fresh training, validation and test frames per trial, two of three layers one signal: the
    two-sided maximum's p-value, calibrated on out-of-fold training and validation frames, keeps
    P(p <= delta) <= delta at every delta (cross-conformal: conservative by a little, not more)."""
    rng = np.random.default_rng(7)
    settings = NoveltyConfig(scores=["mahalanobis", "knn"], layers=["frame", "conv1", "fc4"], k=3, folds=3,
                             fold_frames=5)  # fmt: skip

    def frames(n: int) -> dict[str, np.ndarray]:
        f = _gaussian_layers(rng, n, {"frame": 2, "conv1": 3})
        return f | {"fc4": f["conv1"][:, :2] + 0.1 * rng.normal(size=(n, 2))}

    p = {"mahalanobis": [], "knn": []}
    for _ in range(400):
        scorer, fit = fit_novelty(settings, frames(60), frames(20), seed=0)
        cols = scorer.columns(frames(1))
        for kind in p:
            p[kind].append(cols[f"novelty_p_{kind}"][0])
    assert fit["calibration_frames"] == 80 and fit["folds"] == 3
    for kind, values in p.items():
        values = np.array(values)
        for delta in (0.05, 0.1, 0.25, 0.5):
            rate = np.mean(values <= delta)
            slack = 3 * np.sqrt(delta * (1 - delta) / len(values))
            assert delta - 2 * slack <= rate <= delta + slack, (kind, delta, rate)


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
        (dict(reading="both"), "novelty.reading must be two_sided or one_sided"),
        (dict(combine="median"), "novelty.combine must be max or mean"),
    ],
)
def test_schema_checks(settings, message) -> None:
    with pytest.raises(ConfigError, match=message):
        NoveltyConfig(**settings)
