"""`hydra/launcher=slurm` against a real single-node SLURM cluster (scripts/slurm-local.sh): jobs go through
sbatch as job arrays, run under slurmd, are signalled, checkpointed and requeued by slurmctld."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

from bayesdrive.search.storage import open_storage
from conftest import TINY

ROOT = Path(__file__).resolve().parents[1]
# The launcher's own request for the CPU trainer (one CPU, no GPU per job; the node has this machine's
# cores); the tiny world, one thread per job.
ON_NODE = ("hydra/launcher=slurm", "hydra.launcher.timeout_min=20", *TINY)

pytestmark = [pytest.mark.slow, pytest.mark.slurm, pytest.mark.usefixtures("slurm_cluster")]


def env() -> dict[str, str]:
    """The app's environment; sbatch hands it to the job (tests/ on the path for the test callbacks)."""
    return os.environ | {
        "OMP_NUM_THREADS": "1",
        "HYDRA_FULL_ERROR": "0",
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "tests"), os.environ.get("PYTHONPATH")])),
    }


def app(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), "-m", *ON_NODE, *args],
        cwd=cwd,
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def run_app(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    proc = app(*args, cwd=cwd)
    out, err = proc.communicate(timeout=900)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def record(job_dir: Path) -> dict:
    return json.loads((job_dir / "metrics.json").read_text())


def test_multirun_jobs_run_as_one_slurm_array(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    done = run_app("dropout=spatial,element", f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    records = [record(sweep / job) for job in ("0", "1")]
    assert [r["status"] for r in records] == ["completed", "completed"]
    assert [r["dropout"] for r in records] == ["spatial", "element"]
    assert all(r["test"]["n"] > 0 for r in records)
    slurm = [r["slurm"] for r in records]
    array = slurm[0]["array_job_id"]
    assert [s["array_job_id"] for s in slurm] == [array, array] and [s["array_task_id"] for s in slurm] == [
        0,
        1,
    ]
    assert len({s["job_id"] for s in slurm}) == 2 and all(s["partition"] == "debug" for s in slurm)
    # submitit's own files are named by the array: <array id>_<task>/..._result.pkl
    assert sorted(p.parent.name for p in (sweep / ".submitit").rglob("*_result.pkl")) == [
        f"{array}_0",
        f"{array}_1",
    ]


def test_a_newcomers_cpu_sweep_runs_with_the_launchers_own_resources(tmp_path: Path) -> None:
    """No launcher overrides: the CPU trainer asks for no GPU and one CPU per task, so a CPU-only node
    runs both jobs (a GPU request there is refused: 'Invalid generic resource (gres) specification')."""
    sweep = tmp_path / "sweep"
    command = ["-m", "hydra/launcher=slurm", "dropout=spatial,element", "debug=fast"]
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *command, f"hydra.sweep.dir={sweep}"],
        cwd=tmp_path,
        env=env(),
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    records = [record(sweep / job) for job in ("0", "1")]
    assert [r["status"] for r in records] == ["completed", "completed"]
    script = next((sweep / ".submitit").glob("*/*_submission.sh")).read_text()
    assert "#SBATCH --cpus-per-task=1" in script and "gpus" not in script


def test_signalled_job_is_checkpointed_requeued_and_ends_as_an_uninterrupted_one(tmp_path: Path) -> None:
    common = ("trainer.max_epochs=3", "callbacks=model_checkpoint", "ckpt_path=last", "seed=5")
    marker = tmp_path / "waiting"
    wait = (
        "+callbacks.wait._target_=crash_callback.WaitForSignalAtEpoch",
        "+callbacks.wait.epoch=2",
        f"+callbacks.wait.marker={marker}",
    )
    sweep = tmp_path / "requeued"
    proc = app(*common, *wait, f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    straight = app(*common, f"hydra.sweep.dir={tmp_path / 'straight'}", cwd=tmp_path)  # meanwhile, a CPU each
    job_id = _wait_for(marker, sweep, proc)
    assert (sweep / "0" / "checkpoints" / "last.ckpt").exists()  # epochs 0 and 1 are done
    subprocess.run(["scancel", "--signal=USR2", job_id], check=True)  # what SLURM sends before a time limit
    for done in (proc, straight):
        err = done.communicate(timeout=900)[1]
        assert done.returncode == 0, err[-3000:]
    resumed = _final_record(sweep / "0")
    assert resumed["status"] == "completed" and resumed["slurm"]["restart_count"] == 1
    reference = record(tmp_path / "straight" / "0")
    assert reference["slurm"]["restart_count"] == 0
    assert resumed["convergence"] == reference["convergence"]
    assert resumed["val"] == reference["val"] and resumed["test"] == reference["test"]


def test_sigterm_is_recorded_requeued_and_ends_as_an_uninterrupted_one(tmp_path: Path) -> None:
    common = ("trainer.max_epochs=3", "callbacks=model_checkpoint", "ckpt_path=last", "seed=6")
    marker = tmp_path / "slow"
    slow = (
        "+callbacks.slow._target_=crash_callback.SlowBatches",
        f"+callbacks.slow.marker={marker}",
        "+callbacks.slow.epoch=2",
    )
    sweep = tmp_path / "requeued"
    proc = app(*common, *slow, f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    straight = app(*common, f"hydra.sweep.dir={tmp_path / 'straight'}", cwd=tmp_path)
    job_id = _wait_for(marker, sweep, proc)
    subprocess.run(["scancel", "--signal=TERM", job_id], check=True)  # a time limit's first signal
    stopped = _final_record(sweep / "0", status="interrupted", timeout_s=120)
    assert stopped["interrupted"]["requeued"] is True and stopped["interrupted"]["phase"] == "fit"
    assert Path(stopped["interrupted"]["checkpoint"]).name == "last.ckpt"
    for done in (proc, straight):
        err = done.communicate(timeout=900)[1]
        assert done.returncode == 0, err[-3000:]
    resumed = _final_record(sweep / "0")
    assert resumed["status"] == "completed" and resumed["slurm"]["restart_count"] == 1
    reference = record(tmp_path / "straight" / "0")
    assert resumed["convergence"] == reference["convergence"]
    assert resumed["val"] == reference["val"] and resumed["test"] == reference["test"]


def _final_record(job_dir: Path, status: str = "completed", timeout_s: float = 300) -> dict:
    """The record with `status` once the run has written it: without slurmdbd, submitit can report the job
    done while its requeued run is still finishing (the interrupted run's failure record is seen first)."""
    deadline = time.monotonic() + timeout_s
    while (found := _record_if_any(job_dir))["status"] != status and time.monotonic() < deadline:
        time.sleep(2)
    return found


def _record_if_any(job_dir: Path) -> dict:
    return record(job_dir) if (job_dir / "metrics.json").exists() else {"status": None}


def _wait_for(marker: Path, sweep: Path, proc: subprocess.Popen) -> str:
    """The SLURM job id of the sweep's job, once its first run is waiting at the marker."""
    deadline = time.monotonic() + 600
    while not marker.exists():
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        assert time.monotonic() < deadline, "the job never reached the epoch"
        time.sleep(0.5)
    (submitted,) = (sweep / ".submitit").glob("*/*_submitted.pkl")
    return submitted.parent.name


def test_job_failing_on_the_cluster_is_failed_in_compare(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    done = run_app("dropout.keep_prob.fc=0.5,0.0", f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]  # a failed job does not stop the sweep
    failed = record(sweep / "1")
    assert failed["status"] == "failed" and "dropout.keep_prob.fc must be in (0, 1]" in failed["error"]
    assert "job_id" in failed["slurm"]
    compare = subprocess.run(
        [
            sys.executable,
            "-m",
            "bayesdrive.analysis",
            "compare",
            str(sweep),
            "--out",
            str(tmp_path / "report"),
        ],
        env=env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert compare.returncode == 0, compare.stderr[-3000:]
    shown = compare.stdout + (tmp_path / "report" / "report.md").read_text()
    assert "failed" in shown and "dropout.keep_prob.fc must be in (0, 1]" in shown


def test_partition_that_does_not_exist_is_one_line_and_no_record(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    done = run_app("hydra.launcher.partition=nosuchpart", f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert done.returncode != 0
    lines = [ln for ln in done.stderr.splitlines() if "nosuchpart" in ln]
    assert len(lines) == 1 and "hydra.launcher.partition=nosuchpart" in lines[0], done.stderr[-3000:]
    assert "does not exist" in lines[0] and "debug" in lines[0] and "Traceback" not in done.stderr
    assert not list(sweep.rglob("metrics.json")) and not list(sweep.rglob("*_result.pkl"))


@pytest.mark.postgres
def test_search_trials_run_as_slurm_array_jobs_on_a_postgres_study(tmp_path: Path, postgres_url: str) -> None:
    name = f"slurm-{uuid.uuid4().hex[:8]}"
    sweep = tmp_path / "search"
    done = run_app(
        "hparams_search=steering",
        "trainer.max_epochs=1",
        f"hydra.sweeper.storage={postgres_url}",
        f"hydra.sweeper.study_name={name}",
        "hydra.sweeper.n_trials=2",
        "hydra.sweeper.n_jobs=2",  # one batch of two trials: one array of two tasks
        "hydra.sweeper.heartbeat_interval=1",
        f"hydra.sweep.dir={sweep}",
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    study = optuna.load_study(study_name=name, storage=open_storage(postgres_url))
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2
    slurm = [record(Path(t.user_attrs["job_dir"]))["slurm"] for t in study.trials]
    assert len({s["array_job_id"] for s in slurm}) == 1  # both trials in one array
    assert sorted(s["array_task_id"] for s in slurm) == [0, 1]
