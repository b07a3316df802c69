"""A multirun's progress: the plan from the sweep's overrides, the progress file and console lines of a
real small sweep, and what `compare` says about a sweep that has not finished."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf, open_dict

from bayesdrive.analysis.__main__ import main as analysis_main
from bayesdrive.progress import planned_jobs, summarise
from conftest import hydra_compose

ROOT = Path(__file__).resolve().parents[1]
LAUNCHERS = ["basic", pytest.param("joblib", marks=pytest.mark.slow)]


def _planned(config: str | None, *task: str) -> int | None:
    """The plan of `python train.py -m [+sweep=config] <task>`: the sweep composed, the command line as
    a launch records it (compose() takes no sweep values)."""
    cfg = hydra_compose(*([config] if config else []))
    with open_dict(cfg):
        cfg.hydra.overrides.task = [*([config] if config else []), *task]
    return planned_jobs(cfg)


def test_the_plan_is_the_grid_of_sweep_params_and_command_line() -> None:
    assert _planned("+sweep=paper") == 20
    assert _planned("+sweep=paper", "seed=0,1,2") == 6  # the command line replaces the sweep's seeds
    assert _planned("+sweep=keep_prob_grid") == 90
    assert _planned(None, "dropout=spatial,element", "seed=range(4)", "mc.samples=5") == 8
    assert _planned("hparams_search=steering") == 30  # Optuna: the study's n_trials


def test_the_console_line_counts_outcomes_and_estimates_the_rest() -> None:
    state = {"started": 1000.0, "planned": 10, "jobs": {"0": "completed", "1": "diverged", "2": "running"}}
    s = summarise(state, now=1100.0)
    assert (s["done"], s["completed"], s["failed"], s["running"]) == (2, 1, 1, 1)
    assert s["elapsed_s"] == 100.0 and s["eta_s"] == 400.0  # 50 s a job, 8 to go
    assert s["line"] == (
        "sweep progress: 2/10 jobs done (1 completed, 1 diverged), 1 running, elapsed 1m 40s, ETA 6m 40s"
    )
    assert summarise(state | {"planned": None}, now=1100.0)["eta_s"] is None


@pytest.fixture(scope="module", params=LAUNCHERS)
def sweep(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """4 jobs of a tiny world, the two with batch size 0 failing; returns the sweep dir and stdout."""
    folder = tmp_path_factory.mktemp("sweep") / "multirun"
    launcher = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"] if request.param == "joblib" else []
    env = os.environ | {"OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "0"}
    out = subprocess.run(
        [
            sys.executable,
            "train.py",
            "-m",
            "debug=tiny",
            "mc.precision=fp32",
            "dropout=spatial,element",
            "data.batch_size=8,0",
            *launcher,
            f"hydra.sweep.dir={folder}",
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return folder, out.stdout


def test_progress_file_and_console_after_a_real_multirun(sweep: tuple[Path, str]) -> None:
    folder, stdout = sweep
    progress = json.loads((folder / "progress.json").read_text())
    assert progress["planned"] == 4 and progress["finished"] is True
    assert progress["jobs"] == {"0": "completed", "1": "failed", "2": "completed", "3": "failed"}
    assert (progress["done"], progress["completed"], progress["failed"], progress["running"]) == (4, 2, 2, 0)
    assert progress["failures"] == {"failed": 2} and 0 < progress["elapsed_s"] < 600
    assert progress["line"].startswith("sweep finished: 4/4 jobs done (2 completed, 2 failed), 0 running")
    lines = [line for line in stdout.splitlines() if line.startswith("sweep ")]
    assert [line.split(" jobs done")[0] for line in lines] == [
        "sweep progress: 1/4",
        "sweep progress: 2/4",
        "sweep progress: 3/4",
        "sweep progress: 4/4",
        "sweep finished: 4/4",
    ]
    assert all("ETA" in line for line in lines[:-1]) and "ETA" not in lines[-1]
    assert planned_jobs(OmegaConf.load(folder / "multirun.yaml")) == 4


def test_compare_on_an_unfinished_sweep_says_what_is_missing(
    sweep: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    folder = shutil.copytree(sweep[0], tmp_path / "running")
    (folder / "2" / "metrics.json").unlink()  # job 2 still running
    shutil.rmtree(folder / "3")  # job 3 not started
    progress = json.loads((folder / "progress.json").read_text())
    (folder / "progress.json").write_text(json.dumps(progress | {"finished": False}))
    assert analysis_main(["compare", str(folder)]) == 0
    expected = (
        f"Sweep {folder.resolve()}: 2 of 4 planned jobs finished, 2 missing (1 started without a record, "
        "1 not started); the sweep is still running (or was killed): this report covers the finished "
        "jobs only."
    )
    assert expected in capsys.readouterr().out
    assert expected in (folder / "report" / "report.md").read_text()
    (folder / "progress.json").unlink()  # an older sweep without one: the plan comes from multirun.yaml
    assert analysis_main(["compare", str(folder)]) == 0
    assert f"Sweep {folder.resolve()}: 2 of 4 planned jobs finished, 2 missing" in capsys.readouterr().out
