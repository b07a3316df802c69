"""One stop path for SIGTERM and SIGINT, in every app and every phase.

Inside a phase with safe points (a training or evaluation batch, an MC block, a drive step: `phase`) a
signal only asks to stop, and the phase stops at its next safe point (`check`); anywhere else (composing
the config, loading data, between a sweep's jobs) it stops at once. Either way `Stopped`, a SystemExit with
code 128 + signal, unwinds the app: `except Exception` failure paths let it through, each app writes its
`interrupted` record on the way out (`recording`), and the interpreter exits with the conventional code
without a traceback. A second signal stops at once, and so does a phase that reaches no safe point within
`GRACE_S` of the first, so a stop takes at most GRACE_S plus the writing of the record. A sweep whose
jobs run in worker processes (hydra/launcher=joblib) passes the signal on to them and waits for their
records (at most SWEEP_GRACE_S).

Lightning's own SIGTERM handling is kept, not fought: Lightning composes its handler with ours, stops fit
and evaluation loops after a batch with `SIGTERMException` (syncing DDP ranks), and `phase` turns that
into the same `Stopped`. SIGINT never becomes a KeyboardInterrupt, so Lightning's Ctrl-C path
(exit code 1, no record) is not taken.
"""

from __future__ import annotations

import _thread
import contextlib
import logging
import multiprocessing
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from lightning.pytorch.utilities.exceptions import SIGTERMException
from omegaconf import DictConfig, OmegaConf

from bayesdrive import progress
from bayesdrive.distributed import is_rank_zero
from bayesdrive.records import atomic_write_json, job_record, read_record

log = logging.getLogger(__name__)

SIGNALS = (signal.SIGTERM, signal.SIGINT)
GRACE_S = 20.0  # a phase that reaches no safe point by then is stopped where it is
SWEEP_GRACE_S = GRACE_S + 10.0  # a sweep's process waits that long for its worker processes' jobs
ECHO_S = 1.0  # a signal again within this time is the same one reaching a worker twice (group + forward)


class Stopped(SystemExit):
    """The app was told to stop by `signum`, in `phase`; `where` gathers what the app's record says."""

    def __init__(self, signum: int, phase: str) -> None:
        super().__init__(128 + signum)
        self.signum, self.phase = signum, phase
        self.where: dict[str, Any] = {}
        self.recorded = False  # a job's record (and a sweep's progress) says so already
        # Hydra's config where it stopped: Hydra forgets it while the stop unwinds the sweep
        self.hydra = HydraConfig.get() if HydraConfig.initialized() else None

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name

    def __reduce__(self) -> tuple[Any, ...]:  # a worker process's stop travels back to the sweep's process
        return (Stopped, (self.signum, self.phase), {"where": self.where, "recorded": self.recorded})


class _State:
    phase: str | None = None  # the current phase with safe points; None: stop at once
    last_phase: str | None = None
    requested: int | None = None
    asked_at = 0.0
    forced = False
    recording = False  # writing the interrupted record: later signals wait for it (milliseconds)
    timer: threading.Timer | None = None


_state = _State()


def install() -> None:
    """Route SIGTERM and SIGINT to the stop path (main thread only; idempotent)."""
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            signal.signal(signum, _on_signal)


def reset() -> None:
    """Forget a stop request (an app that runs again in the same process starts clean)."""
    if _state.timer is not None:
        _state.timer.cancel()
    _state.phase = _state.last_phase = _state.requested = _state.timer = None
    _state.forced = False


def _here() -> str:
    if _state.phase is not None:
        return _state.phase
    return f"after {_state.last_phase}" if _state.last_phase else "startup"


def _on_signal(signum: int, frame: Any) -> None:
    if _state.forced:
        raise Stopped(_state.requested or signum, _here())
    if _state.recording or (_state.requested and time.monotonic() - _state.asked_at < ECHO_S):
        return
    if _state.requested is None and _state.phase is not None:
        _defer(signum)
        return
    if _state.requested is None and (workers := _sweep_workers()):
        _stop_sweep(signum, workers)
    raise Stopped(_state.requested or signum, _here())


def _sweep_workers() -> list[multiprocessing.process.BaseProcess]:
    """The worker processes running a joblib sweep's jobs (not, say, a data loader's workers)."""
    return [p for p in multiprocessing.active_children() if type(p).__name__ == "LokyProcess"]


def _defer(signum: int) -> None:
    """Ask the phase to stop at its next safe point, and force it after GRACE_S."""
    _state.requested, _state.asked_at = signum, time.monotonic()
    print(
        f"{signal.Signals(signum).name}: stopping after the current step of {_state.phase} "
        f"(at most {GRACE_S:.0f} s; again: at once)",
        file=sys.stderr,
        flush=True,
    )
    _state.timer = threading.Timer(GRACE_S, _force, args=(signum,))
    _state.timer.daemon = True
    _state.timer.start()


def _stop_sweep(signum: int, workers: list[multiprocessing.process.BaseProcess]) -> None:
    """A sweep's process whose jobs run in workers (joblib): pass the signal on (`kill PID` reaches this
    process alone; Ctrl-C all, the repeat is an echo), wait up to SWEEP_GRACE_S until no job is running
    in progress.json, i.e. each has written its record, then let the stop unwind the sweep."""
    _state.requested, _state.asked_at = signum, time.monotonic()
    name = signal.Signals(signum).name
    wait = f"at most {SWEEP_GRACE_S:.0f} s"
    print(f"{name}: stopping the {len(workers)} running job(s) ({wait})", file=sys.stderr, flush=True)
    for worker in workers:
        with contextlib.suppress(OSError, TypeError):
            os.kill(worker.pid, signum)  # type: ignore[arg-type]
    sweep_dir = Path(str(HydraConfig.get().sweep.dir)) if HydraConfig.initialized() else None
    deadline = time.monotonic() + SWEEP_GRACE_S
    while time.monotonic() < deadline and any(w.is_alive() for w in workers):
        state = progress.read_progress(sweep_dir) if sweep_dir else None
        if state is not None and progress.RUNNING not in state.get("jobs", {}).values():
            return
        time.sleep(0.2)


def _force(signum: int) -> None:
    """The grace time is up: stop the main thread where it is."""
    _state.forced = True
    _thread.interrupt_main(signum)


def requested() -> int | None:
    return _state.requested


def check() -> None:
    """A safe point: stop here if a signal asked to. Under DDP only `SafePoints`' synced points are:
    a rank that stopped alone would leave the others waiting in a collective."""
    if _state.requested is not None and not _distributed():
        _stop(_state.requested)


def _stop(signum: int) -> None:
    if _state.timer is not None:
        _state.timer.cancel()
    raise Stopped(signum, _here())


def _distributed() -> bool:
    return (
        torch.distributed.is_available()
        and torch.distributed.is_initialized()
        and (torch.distributed.get_world_size() > 1)
    )


@contextlib.contextmanager
def phase(name: str) -> Iterator[None]:
    """A stretch of work with safe points: a signal inside it waits for the next `check`."""
    outer = _state.phase
    _state.phase = name
    try:
        check()  # a request made just before the phase began
        yield
    except SIGTERMException:  # Lightning's loops stopping after a batch: the same stop
        raise Stopped(signal.SIGTERM, name) from None
    finally:
        _state.phase, _state.last_phase = outer, name


class SafePoints(pl.Callback):
    """Every training, validation and test batch's end is a safe point. Under DDP the ranks must stop at
    the same point, on rank 0's word (as Lightning's own SIGTERM check does), so only the points every
    rank passes equally often are: training batches (their gradients are reduced together) and the end
    of each evaluation pass, not evaluation batches, which ranks may hold unequal numbers of."""

    def on_train_batch_end(self, trainer: pl.Trainer, *args: Any, **kwargs: Any) -> None:
        _synced_check(trainer)

    def on_validation_batch_end(self, *args: Any, **kwargs: Any) -> None:
        check()

    def on_test_batch_end(self, *args: Any, **kwargs: Any) -> None:
        check()

    def on_validation_epoch_end(self, trainer: pl.Trainer, *args: Any) -> None:
        _synced_check(trainer)

    def on_test_epoch_end(self, trainer: pl.Trainer, *args: Any) -> None:
        _synced_check(trainer)


def _synced_check(trainer: pl.Trainer) -> None:
    if not _distributed():
        check()
        return
    flag = torch.tensor([_state.requested or 0], device=trainer.strategy.root_device)
    torch.distributed.broadcast(flag, src=0)
    if int(flag.item()):
        _stop(int(flag.item()))


def resume_command(script: str, overrides: list[str], resume: list[str], multirun: bool = False) -> str:
    """`python script [-m] overrides... resume...`, quoted for a shell; a key in `resume` replaces its
    value in `overrides`."""
    keys = {r.split("=", 1)[0] for r in resume}
    kept = [o for o in overrides if o.split("=", 1)[0].lstrip("+~") not in keys]
    return " ".join(["python", script, *(["-m"] if multirun else []), *map(shlex.quote, [*kept, *resume])])


@contextlib.contextmanager
def recording(cfg: DictConfig, record: Path, script: str, **fields: Any) -> Iterator[None]:
    """An app's body: stopped, it leaves `record` with status `interrupted` (and `fields`) and says how
    to resume.

    The section `interrupted` holds the signal, the phase, what the app put in `Stopped.where` (a
    training job: epoch, step, checkpoint) and `resume`, the command that runs the job again in its own
    folder (a training job: from its checkpoint). In a multirun the sweep's progress
    file marks the job interrupted and gives the command that resumes the whole sweep.
    """
    started = time.time()
    try:
        yield
    except Stopped as stop:
        extra = []
        if stop.where.get("checkpoint"):
            extra.append(f"ckpt_path={stop.where['checkpoint']}")
        section = {"signal": stop.signal_name, "phase": stop.phase, **stop.where}
        section["resume"] = _job_resume(script, Path(str(cfg.paths.output_dir)), extra)
        _state.recording = True
        try:
            if is_rank_zero():
                section["requeued"] = requeue(stop.signum)
                runtime = round(time.time() - started, 2)
                atomic_write_json(
                    record, job_record(cfg, "interrupted", **fields, interrupted=section, runtime_s=runtime)
                )
                print(
                    f"stopped by {stop.signal_name} in {stop.phase}: {record}\nresume: {section['resume']}",
                    file=sys.stderr,
                    flush=True,
                )
                _mark_sweep(stop, script, in_job=True)
        finally:
            _state.recording = False
        stop.recorded = True
        raise


def requeue(signum: int) -> bool:
    """SIGTERM inside a job of `hydra/launcher=slurm` (a time limit, `scancel --signal=TERM`): requeue it, as
    submitit does on USR2, at most `max_num_timeout` times (SLURM_RESTART_COUNT). With `ckpt_path=last`
    the requeued run resumes from the job's last checkpoint."""
    if signum != signal.SIGTERM or "SLURM_JOB_ID" not in os.environ or not HydraConfig.initialized():
        return False
    launcher = HydraConfig.get().launcher
    if not str(launcher.get("_target_", "")).endswith("SlurmLauncher"):
        return False
    if int(os.environ.get("SLURM_RESTART_COUNT", "0")) >= int(launcher.get("max_num_timeout", 0)):
        log.warning("SIGTERM: not requeued, hydra.launcher.max_num_timeout requeues are used up")
        return False
    array = os.environ.get("SLURM_ARRAY_JOB_ID")
    job = f"{array}_{os.environ['SLURM_ARRAY_TASK_ID']}" if array else os.environ["SLURM_JOB_ID"]
    try:
        done = subprocess.run(["scontrol", "requeue", job], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as err:
        log.warning("SIGTERM: requeueing SLURM job %s failed: %s", job, err)
        return False
    if done.returncode:
        log.warning("SIGTERM: requeueing SLURM job %s failed: %s", job, done.stderr.strip())
    return done.returncode == 0


def run_app(main: Callable[[], Any], script: str) -> None:
    """An app's entry point: the stop path from the start; a sweep stopped between jobs says so."""
    install()
    try:
        main()
    except Stopped as stop:
        if not stop.recorded and is_rank_zero():
            _mark_sweep(stop, script, in_job=False)
        raise


def _job_overrides() -> list[str]:
    return list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []


def _job_resume(script: str, output_dir: Path, extra: list[str]) -> str:
    here = [f"hydra.run.dir={output_dir.resolve()}", "hydra.mode=RUN"]  # one job, even of a named sweep
    return resume_command(script, _job_overrides(), [*extra, *here])


def _ended_jobs(sweep_dir: Path) -> dict[str, str]:
    """Stopped between jobs: a job still `running` in the progress file ended before its callback could
    say so; its record's status (none: interrupted)."""
    state = progress.read_progress(sweep_dir) or {}
    running = [num for num, status in state.get("jobs", {}).items() if status == progress.RUNNING]
    return {num: _record_status(sweep_dir / num) for num in running}


def _record_status(job_dir: Path) -> str:
    try:
        return str(read_record(job_dir / "metrics.json")["status"])
    except (OSError, ValueError, KeyError, TypeError):
        return "interrupted"


def _mark_sweep(stop: Stopped, script: str, in_job: bool) -> None:
    """In a multirun: the job interrupted in progress.json (unless stopped between jobs), and the command
    that resumes the sweep (its own command line, `multirun.yaml`, in its folder with `ckpt_path=last`)."""
    hydra_cfg = stop.hydra
    if hydra_cfg is None or hydra_cfg.mode != RunMode.MULTIRUN:
        return
    job = str(hydra_cfg.job.num) if in_job else None
    sweep_dir = Path(str(hydra_cfg.sweep.dir)).resolve()
    saved = sweep_dir / "multirun.yaml"
    given = OmegaConf.load(saved).hydra.overrides if saved.exists() else {"hydra": [], "task": []}
    # the launcher and its settings too (hydra/launcher=joblib), not the mode: `-m` says it
    task = [o for o in given["hydra"] if not o.startswith("hydra.mode=")] + list(given["task"])
    again = [f"hydra.sweep.dir={sweep_dir}", *(["ckpt_path=last"] if script == "train.py" else [])]
    stopped = {
        "signal": stop.signal_name,
        "job": job,
        "phase": stop.phase if job is not None else "between jobs",
        "resume": resume_command(script, list(task), again, multirun=True),
    }
    if job is not None:
        state = progress.update(sweep_dir, jobs={job: "interrupted"}, stopped=stopped)
    else:  # a worker's job may have said how to resume already (joblib)
        said = (progress.read_progress(sweep_dir) or {}).get("stopped")
        state = progress.update(sweep_dir, jobs=_ended_jobs(sweep_dir), stopped=said or stopped)
    print(f"{state['line']}\nresume the sweep: {stopped['resume']}", file=sys.stderr, flush=True)
