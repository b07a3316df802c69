"""DDP inside Hydra apps: child ranks re-run only their parent's job; a job's ranks never leak into the next.

Lightning's `strategy="ddp"` starts ranks 1..N-1 by re-running `sys.argv`. Inside `python train.py -m ...`
that re-runs the whole sweep in every child; outside a sweep a child re-evaluates the `${now:...}` run
dir. `HydraDDPStrategy` builds each child's command from the running job's `HydraConfig` instead: the
job's own overrides, `hydra.run.dir` pinned to the job's output dir, no `.hydra/` snapshot and no log
file. When the job ends (`DDPJobCleanup`, a Hydra callback) the parent waits for its children, closes the
process group and restores the environment, so the next job of a sweep launches its own ranks.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from typing import Any

import torch
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from lightning.pytorch.strategies import DDPStrategy
from lightning.pytorch.strategies.launchers import _SubprocessScriptLauncher
from lightning.pytorch.utilities import rank_zero_only

log = logging.getLogger(__name__)

# Where the entry script of the Hydra app is recorded; environment variables travel into launcher workers
# (submitit, joblib), whose own `sys.argv` is not the app's.
ENTRY_ENV = "BAYESDRIVE_ENTRY"
# What Lightning's launcher sets for the ranks of one job.
DDP_ENV = ("MASTER_ADDR", "MASTER_PORT", "NODE_RANK", "LOCAL_RANK", "WORLD_SIZE")
CHILD_TIMEOUT_S = 60.0  # finished children exit in seconds; longer means they wait on a failed rank 0


def remember_entry(path: str) -> None:
    """Record the Hydra app child ranks re-run (call it from the app's `__main__` block)."""
    os.environ[ENTRY_ENV] = os.path.abspath(path)


def is_rank_zero() -> bool:
    """True in the process that writes a job's files (rank 0, also before any process group exists)."""
    return rank_zero_only.rank == 0


def entry_command() -> list[str]:
    """`python <app>` for a child rank: the recorded entry script, else this process's main module."""
    script = os.environ.get(ENTRY_ENV)
    if script:
        return [sys.executable, script]
    import __main__

    spec = getattr(__main__, "__spec__", None)
    if spec is not None:
        return [sys.executable, "-m", spec.name]
    return [sys.executable, os.path.abspath(sys.argv[0])]


def child_command(local_rank: int) -> tuple[list[str], str | None]:
    """Command and working dir of child rank `local_rank` of the Hydra job running in this process."""
    if not HydraConfig.initialized():
        return [*entry_command(), *sys.argv[1:]], None
    hc = HydraConfig.get()
    command = [*entry_command(), f"--config-name={hc.job.config_name}"]
    for source in hc.runtime.config_sources:
        if source.schema == "file" and source.provider in ("main", "command-line"):
            flag = "--config-path" if source.provider == "main" else "--config-dir"
            command.append(f"{flag}={source.path}")
    command += [
        *hc.overrides.task,
        f'hydra.run.dir="{hc.runtime.output_dir}"',
        "hydra.output_subdir=null",
        f"hydra.job.chdir={str(bool(hc.job.chdir)).lower()}",
        "hydra/job_logging=stdout",
    ]
    return command, hc.runtime.cwd


class JobLauncher(_SubprocessScriptLauncher):
    """Lightning's script launcher with children that run exactly this job (see `child_command`)."""

    launched: list[JobLauncher] = []  # launchers of this process whose job has not ended yet

    def _call_children_scripts(self) -> None:
        self._check_can_spawn_children()
        self.saved_env = {key: os.environ.get(key) for key in DDP_ENV}
        JobLauncher.launched.append(self)
        env = self.cluster_environment
        os.environ.update(
            MASTER_ADDR=env.main_address,
            MASTER_PORT=str(env.main_port),
            NODE_RANK=str(env.node_rank()),
            LOCAL_RANK=str(env.local_rank()),
            WORLD_SIZE=str(self.num_processes * self.num_nodes),
        )
        for local_rank in range(1, self.num_processes):
            command, cwd = child_command(local_rank)
            log.debug("starting rank %d: %s", local_rank, " ".join(command))
            self.procs.append(
                subprocess.Popen(command, env=os.environ | {"LOCAL_RANK": str(local_rank)}, cwd=cwd)
            )

    def finish(self, timeout: float = CHILD_TIMEOUT_S) -> list[int]:
        """Wait for the children (killing stragglers), restore the environment; the children's exit codes."""
        procs = list(self.procs)
        self.procs.clear()  # the observer thread shares this list: an empty one ends it quietly
        codes = []
        for proc in procs:
            try:
                codes.append(proc.wait(timeout))
            except subprocess.TimeoutExpired:
                proc.kill()
                codes.append(proc.wait())
        for key, value in self.saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        return codes


class HydraDDPStrategy(DDPStrategy):
    """`DDPStrategy` whose child ranks run only the current Hydra job (multirun-safe, one run dir)."""

    def _configure_launcher(self) -> None:
        super()._configure_launcher()
        if type(self._launcher) is _SubprocessScriptLauncher:
            assert self.cluster_environment is not None
            self._launcher = JobLauncher(self.cluster_environment, self.num_processes, self.num_nodes)


def finish_job() -> None:
    """End this process's part in the job's process group, so the next job in this process starts clean."""
    while JobLauncher.launched:
        codes = JobLauncher.launched.pop().finish()
        if any(codes):
            log.warning("child ranks exited with codes %s", codes)
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()


class DDPJobCleanup(Callback):
    """Hydra callback: `finish_job` after every job, in single runs and in every launcher's sweeps."""

    def on_job_end(self, config: Any, job_return: Any, **kwargs: Any) -> None:
        finish_job()
