"""Predictions-table rows and figure images of one evaluation."""

from __future__ import annotations

import numpy as np

from bayesdrive.figures import reliability_curve
from bayesdrive.tracking.media import evaluation_figures, figure_image, frame_conditions, prediction_rows


def _arrays(n: int = 50) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    target = rng.normal(0, 0.01, n)
    return {
        "index": np.arange(100, 100 + n),
        "target": target,
        "mean": target + 0.001,
        "var": np.full(n, 4e-6),
    }


def test_rows_are_a_seeded_sample_in_frame_order() -> None:
    arrays = _arrays()
    rows = prediction_rows(arrays, rows=10, seed=3)
    assert len(rows) == 10 and rows == prediction_rows(arrays, rows=10, seed=3)
    assert rows != prediction_rows(arrays, rows=10, seed=4)
    frames = [r[0] for r in rows]
    assert frames == sorted(frames) and len(set(frames)) == 10
    for frame, truth, mean, sigma, _ in rows:
        i = frame - 100
        assert truth == arrays["target"][i] and mean == arrays["mean"][i] and sigma == np.float64(2e-3)
    assert len(prediction_rows(arrays, rows=500, seed=0)) == 50


def test_condition_is_the_tags_else_the_turn() -> None:
    index = np.array([0, 2])
    tags = {"weather": np.array(["rain", "sun", "fog"]), "light": np.array(["day", "day", "night"])}
    assert frame_conditions(index, np.zeros(2), tags) == ["light=day,weather=rain", "light=night,weather=fog"]
    assert frame_conditions(index, np.array([0.0, 0.01]), None) == ["straight", "left"]
    assert frame_conditions(index, np.array([-0.05, 1e-4]), {}) == ["right", "straight"]


def test_figures_render_to_images() -> None:
    curves = {"reliability": {"expected": [0.1, 0.5, 0.9], "observed": [0.2, 0.5, 0.8]}}
    figs = evaluation_figures(_arrays(), curves, "val")
    assert sorted(figs) == ["prediction_bands", "reliability", "variance"]
    image = figure_image(reliability_curve(curves["reliability"]), dpi=50)
    assert image.mode == "RGB" and image.size == (225, 225)  # 4.5 in x 50 dpi
