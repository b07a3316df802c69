"""SIGTERM and SIGINT: a phase stops at its next safe point, the app leaves an `interrupted` record and a
checkpoint that resumes to the numbers of an uninterrupted run, and exits with 128 + signal."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bayesdrive import stopping
from bayesdrive.progress import read_progress
from conftest import TINY

ROOT = Path(__file__).resolve().parents[1]
BOUND_S = stopping.GRACE_S + 10  # the stated bound, with room for a loaded 2-core machine
JOB = (*TINY, "trainer.max_epochs=4", "callbacks=model_checkpoint", "seed=3")


@pytest.fixture
def handlers() -> Iterator[None]:
    saved = {s: signal.getsignal(s) for s in stopping.SIGNALS}
    stopping.reset()
    stopping.install()
    yield
    stopping.reset()
    for s, h in saved.items():
        signal.signal(s, h)


def test_inside_a_phase_the_stop_waits_for_the_next_safe_point(handlers: None) -> None:
    with pytest.raises(stopping.Stopped) as stopped, stopping.phase("fit"):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        assert stopping.requested() == signal.SIGTERM  # asked, not yet stopped
        stopping.check()
    assert (stopped.value.code, stopped.value.phase, stopped.value.signal_name) == (143, "fit", "SIGTERM")


def test_outside_a_phase_and_on_a_second_signal_the_stop_is_at_once(
    handlers: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(stopping, "ECHO_S", 0.1)
    with pytest.raises(stopping.Stopped) as outside:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)
    assert (outside.value.code, outside.value.phase) == (130, "startup")
    stopping.reset()
    with pytest.raises(stopping.Stopped) as second, stopping.phase("test"):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)
        pytest.fail("the second SIGINT did not stop")
    assert (second.value.code, second.value.phase) == (130, "test")


def test_a_phase_without_a_safe_point_is_stopped_after_the_grace_time(
    handlers: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(stopping, "GRACE_S", 0.3)
    t0 = time.monotonic()
    with pytest.raises(stopping.Stopped), stopping.phase("drive episode"):
        os.kill(os.getpid(), signal.SIGTERM)
        while time.monotonic() - t0 < 10:
            time.sleep(0.01)
    assert time.monotonic() - t0 < 5


def test_a_drive_episode_stops_at_its_next_step(handlers: None) -> None:
    sys.path.insert(0, str(ROOT / "tests" / "control"))
    from closed_loop_kit import make_episode

    episode = make_episode(steps=200)
    steps: list[int] = []
    human = episode.human.respond
    episode.human.respond = lambda k: (steps.append(1), human(k))[1]  # type: ignore[method-assign]
    with pytest.raises(stopping.Stopped) as stopped, stopping.phase("drive episode"):
        os.kill(os.getpid(), signal.SIGTERM)
        episode.run(seed=0)
    assert stopped.value.phase == "drive episode" and len(steps) == 0  # not one step after the signal


def test_the_resume_command_replaces_keys_and_quotes_values() -> None:
    command = stopping.resume_command(
        "train.py", ["seed=1", "ckpt_path=x", "+a=b c"], ["ckpt_path=/r/last.ckpt"]
    )
    assert command == "python train.py seed=1 '+a=b c' ckpt_path=/r/last.ckpt"
    assert shlex.split(command)[-1] == "ckpt_path=/r/last.ckpt"


# ---- the apps, as subprocesses -------------------------------------------------------------------
def env() -> dict[str, str]:
    """One thread per app, tests/ on the path for the test callbacks."""
    return os.environ | {
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "tests"), os.environ.get("PYTHONPATH")])),
    }


def start(script: str, *args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(ROOT / script), *args],
        cwd=cwd,
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def slow(marker: Path, stage: str = "fit", epoch: int = 0, batch_s: float = 0.5) -> tuple[str, ...]:
    return (
        "+callbacks.slow._target_=crash_callback.SlowBatches",
        f"+callbacks.slow.marker={marker}",
        f"+callbacks.slow.stage={stage}",
        f"+callbacks.slow.epoch={epoch}",
        f"+callbacks.slow.batch_s={batch_s}",
    )


def signal_when(
    proc: subprocess.Popen, ready: Path | Callable[[], bool], signum: int, timeout_s: float = 300
) -> float:
    """Send `signum` once `ready` (a file, or a predicate) holds; the seconds until the process exits."""
    deadline = time.monotonic() + timeout_s
    while not (ready.exists() if isinstance(ready, Path) else ready()):
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        assert time.monotonic() < deadline, "the process never got there"
        time.sleep(0.1)
    proc.send_signal(signum)
    t0 = time.monotonic()
    proc.output = proc.communicate(timeout=BOUND_S + 60)  # type: ignore[attr-defined]
    return time.monotonic() - t0


def record(folder: Path, name: str = "metrics.json") -> dict:
    return json.loads((folder / name).read_text())


def resume(command: str, cwd: Path) -> subprocess.CompletedProcess:
    args = shlex.split(command)
    assert args[:2] == ["python", args[1]]
    done = subprocess.run(
        [sys.executable, str(ROOT / args[1]), *args[2:]], cwd=cwd, env=env(), capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def same_numbers(a: dict, b: dict) -> None:
    assert a["status"] == b["status"] == "completed"
    assert a["convergence"] == b["convergence"]
    assert a["val"] == b["val"] and a["test"] == b["test"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The job uninterrupted."""
    folder = tmp_path_factory.mktemp("reference")
    proc = start("train.py", *JOB, f"hydra.run.dir={folder}", cwd=folder)
    assert proc.wait(timeout=900) == 0, proc.communicate()[1][-3000:]
    return record(folder)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_job_stopped_in_fit_records_it_and_resumes_to_the_same_numbers(
    signum: int, reference: dict, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    marker = tmp_path / "epoch2"
    proc = start("train.py", *JOB, *slow(marker, epoch=2), f"hydra.run.dir={run}", cwd=tmp_path)
    took = signal_when(proc, marker, signum)
    assert proc.returncode == 128 + signum and took < BOUND_S
    stopped = record(run)
    section = stopped["interrupted"]
    assert stopped["status"] == "interrupted" and stopped["method"] == "mc_dropout"
    assert section["signal"] == signal.Signals(signum).name and section["phase"] == "fit"
    assert section["epoch"] == 2 and section["step"] > 0
    assert section["checkpoint"] == str((run / "checkpoints" / "last.ckpt").resolve())
    assert not (run / "predictions").exists()  # nothing that looks like a result
    resume(section["resume"], tmp_path)
    same_numbers(record(run), reference)


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["validate", "test"])
def test_a_job_stopped_in_its_evaluation_after_fit_resumes_to_the_same_numbers(
    stage: str, reference: dict, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    marker = tmp_path / stage
    proc = start("train.py", *JOB, *slow(marker, stage), f"hydra.run.dir={run}", cwd=tmp_path)
    took = signal_when(proc, marker, signal.SIGTERM)
    assert proc.returncode == 143 and took < BOUND_S
    section = record(run)["interrupted"]
    assert section["phase"] == stage and section["epoch"] == 4  # fit is done
    assert Path(section["checkpoint"]).name == "last.ckpt"
    assert not (run / "predictions").exists()
    resume(section["resume"], tmp_path)
    same_numbers(record(run), reference)


@pytest.mark.slow
def test_evaluate_stopped_in_its_draw_writes_no_result(reference: dict, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    log = out / "evaluate.log"
    job = Path(reference["checkpoint"]).parents[1]
    args = (f"ckpt={job}", "mc.samples=50000", "mc.cache=false", f"hydra.run.dir={out}")
    proc = start("evaluate.py", *args, cwd=tmp_path)
    took = signal_when(proc, lambda: log.exists() and "MC draw of test" in log.read_text(), signal.SIGINT)
    assert proc.returncode == 130 and took < BOUND_S
    stopped = record(out, "evaluation.json")
    assert stopped["status"] == "interrupted" and stopped["interrupted"]["phase"] == "MC draw of test"
    assert not (out / "t_curve.csv").exists() and not (out / "predictions").exists()


@pytest.mark.slow
def test_a_sweep_stopped_during_a_job_starts_no_other_and_resumes(reference: dict, tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    marker = tmp_path / "epoch2"
    args = ("-m", *JOB, "dropout=spatial,element", f"hydra.sweep.dir={sweep}")
    proc = start("train.py", *args, *slow(marker, epoch=2), cwd=tmp_path)
    took = signal_when(proc, marker, signal.SIGTERM)
    assert proc.returncode == 143 and took < BOUND_S
    assert record(sweep / "0")["status"] == "interrupted" and not (sweep / "1").exists()
    state = read_progress(sweep)
    assert state["jobs"] == {"0": "interrupted"} and state["stopped"]["job"] == "0"
    assert "stopped by SIGTERM" in state["line"]
    resume(state["stopped"]["resume"], tmp_path)
    assert read_progress(sweep)["jobs"] == {"0": "completed", "1": "completed"}
    same_numbers(record(sweep / "0"), reference)  # spatial, the default: the reference


@pytest.mark.slow
def test_a_sweep_stopped_between_jobs_resumes_with_the_jobs_left(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    marker = tmp_path / "job-ended"
    pause = (
        "+hydra.callbacks.pause._target_=crash_callback.PauseAfterJob",
        f"+hydra.callbacks.pause.marker={marker}",
    )
    args = ("-m", *TINY, "seed=0,1", f"hydra.sweep.dir={sweep}", *pause)
    proc = start("train.py", *args, cwd=tmp_path)
    took = signal_when(proc, marker, signal.SIGINT)
    assert proc.returncode == 130 and took < BOUND_S
    assert record(sweep / "0")["status"] == "completed" and not (sweep / "1").exists()
    state = read_progress(sweep)
    assert state["stopped"]["job"] is None and state["stopped"]["phase"] == "between jobs"
    first = (sweep / "0" / "metrics.json").stat().st_mtime_ns
    resume(state["stopped"]["resume"], tmp_path)
    assert (sweep / "0" / "metrics.json").stat().st_mtime_ns == first  # not run again
    assert record(sweep / "1")["status"] == "completed"


@pytest.mark.slow
def test_a_joblib_sweep_passes_the_signal_to_its_workers_and_records_their_jobs(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    marker = tmp_path / "epoch2"
    launcher = ("hydra/launcher=joblib", "hydra.launcher.n_jobs=2")
    args = ("-m", *JOB, "trainer.max_epochs=100", "seed=3,4", *launcher, f"hydra.sweep.dir={sweep}")
    proc = start("train.py", *args, *slow(marker, epoch=1), cwd=tmp_path)
    both_fit = [sweep / job / "checkpoints" / "last.ckpt" for job in ("0", "1")]
    # to the sweep's process only, as `kill PID` sends, once both jobs are training
    took = signal_when(proc, lambda: all(p.exists() for p in both_fit), signal.SIGTERM)
    assert proc.returncode == 143 and took < stopping.SWEEP_GRACE_S + 10, proc.output[1][-3000:]
    for job in ("0", "1"):
        section = record(sweep / job)["interrupted"]
        assert section["phase"] == "fit" and section["signal"] == "SIGTERM"
    state = read_progress(sweep)
    assert state["jobs"] == {"0": "interrupted", "1": "interrupted"}
    assert "hydra/launcher=joblib" in state["stopped"]["resume"]


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["fit", "test"])
def test_a_ddp_job_stops_on_every_rank_at_one_point(stage: str, tmp_path: Path) -> None:
    run = tmp_path / "run"
    marker = tmp_path / stage
    epochs = 100 if stage == "fit" else 2
    args = (*JOB, "trainer=ddp_cpu", f"trainer.max_epochs={epochs}", f"hydra.run.dir={run}")
    proc = start("train.py", *args, *slow(marker, stage, epoch=2 if stage == "fit" else 0), cwd=tmp_path)
    took = signal_when(proc, marker, signal.SIGTERM)  # rank 0; Lightning passes it on to rank 1
    assert proc.returncode == 143 and took < BOUND_S, proc.output[1][-3000:]
    section = record(run)["interrupted"]
    assert section["phase"] == stage and section["epoch"] >= 2  # in fit from epoch 2; test after fit's 2
    assert Path(section["checkpoint"]).name == "last.ckpt"
    assert not (run / "predictions").exists()
    ranks = subprocess.run(["pgrep", "-f", f"hydra.run.dir={run}"], capture_output=True, text=True)
    assert ranks.stdout.strip() == ""  # no rank left waiting in a collective
