"""The loss figure: a predict-zero reference line at the validation baseline, whole-number epoch ticks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from planted import write_job

from bayesdrive import figures
from bayesdrive.analysis import plots
from bayesdrive.analysis.compare import compare


def _zero_lines(fig) -> list[float]:
    (ax,) = fig.axes
    return [float(line.get_ydata()[0]) for line in ax.lines if line.get_label() == "predict zero (val)"]


def test_reference_line_and_integer_epoch_ticks() -> None:
    runs = {"train_loss": [[3e-4, 2e-4, 1e-4]], "val_loss": [[4e-4, 3e-4, 2e-4]]}
    fig = figures.loss_curves({"spatial": runs}, zero_level=4.3e-4)
    (ax,) = fig.axes
    assert _zero_lines(fig) == [pytest.approx(4.3e-4)]
    (line,) = [line for line in ax.lines if line.get_label() == "predict zero (val)"]
    assert np.ptp(line.get_ydata()) == 0  # horizontal
    fig.canvas.draw()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)
    assert _zero_lines(figures.loss_curves({"spatial": runs})) == []


class _Capture:
    def save(self, fig, name: str, caption: str) -> None:
        self.fig, self.name, self.caption = fig, name, caption


def test_the_report_draws_the_jobs_predict_zero_level(tmp_path: Path) -> None:
    for num, (kind, rmse_zero) in enumerate([("spatial", 0.02), ("spatial", 0.02), ("element", 0.03)]):
        write_job(
            tmp_path / str(num),
            [f"dropout={kind}", f"seed={num}"],
            seed=num,
            baselines={"val": {"rmse_zero": rmse_zero}},
            convergence={"train_loss": [3e-4, 2e-4], "val_loss": [4e-4, 3e-4]},
        )
    capture = _Capture()
    plots.loss_figure(compare([tmp_path], metrics=[], claims=[]), capture)
    assert _zero_lines(capture.fig) == [pytest.approx(0.02**2)]  # the median over jobs
    assert "predicting zero" in capture.caption
