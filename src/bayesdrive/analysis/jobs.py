"""Jobs of one or more sweep folders: their records, swept factors and groups of seeds.

A job is a folder with `.hydra/overrides.yaml`; its record is `metrics.json` (a job killed before it
wrote one is `missing`; one the sweep's `progress.json` has running is `running`). The swept factors are
the override keys whose values differ between jobs, except the seed: a group is one combination of them,
its members the seeds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from omegaconf import OmegaConf

from bayesdrive.errors import ConfigError
from bayesdrive.progress import RUNNING, planned_jobs, read_progress
from bayesdrive.records import UNHASHED_KEYS

NOT_A_FACTOR = ("seed",)
DEFAULT = "(default)"
ASSEMBLED = ("ensemble", "seeds")  # the override of an ensemble assembled from a sweep's seeds (ensemble.py)
INTERRUPTED = "interrupted"


@dataclass
class Job:
    path: Path
    record: dict[str, Any]
    overrides: dict[str, str]
    factors: dict[str, str] = field(default_factory=dict)
    recorded: bool = True  # it wrote metrics.json (a running or killed job has not)

    @property
    def status(self) -> str:
        return str(self.record.get("status", "missing"))

    @property
    def ok(self) -> bool:
        return self.status == "completed"

    @property
    def assembled(self) -> bool:
        """An ensemble assembled after the sweep from its jobs' predictions, not a job the sweep ran."""
        return self.overrides.get(ASSEMBLED[0]) == ASSEMBLED[1]

    def value(self, metric: str) -> float:
        """`test/rmse` -> record['test']['rmse'], `runtime_s` -> record['runtime_s']; NaN if absent."""
        node: Any = self.record
        for part in metric.split("/"):
            node = node.get(part) if isinstance(node, dict) else None
        return float(node) if isinstance(node, int | float) and not isinstance(node, bool) else math.nan


def parse_overrides(lines: Iterable[str]) -> dict[str, str]:
    """`+sweep=paper` -> {"sweep": "paper"}; deletions (`~key`) and hydra.* settings are left out."""
    out = {}
    for line in lines:
        key, sep, value = str(line).partition("=")
        key = key.lstrip("+")
        if sep and not key.startswith(("~", "hydra.", "hydra/")):
            out[key] = value
    return out


def load_job(folder: Path, state: str | None = None) -> Job:
    """`state`: what the sweep's progress.json says of the job; it names a job without a record, which is
    running (or was interrupted before it wrote one) rather than lost."""
    with open(folder / ".hydra" / "overrides.yaml") as f:
        overrides = parse_overrides(yaml.safe_load(f) or [])
    record_path = folder / "metrics.json"
    if record_path.is_file():
        try:
            record = json.loads(record_path.read_text())
        except json.JSONDecodeError as err:
            record = {"status": "failed", "error": f"unreadable metrics.json: {err}"}
        return Job(folder.resolve(), record, overrides)
    if state in (RUNNING, INTERRUPTED):
        record = {"status": state, "error": f"no metrics.json; the sweep's progress.json has it {state}"}
    else:
        record = {"status": "missing", "error": "no metrics.json (the job was killed or is still running)"}
    return Job(folder.resolve(), record, overrides, recorded=False)


def progress_states(sweep_dir: Path) -> dict[str, str]:
    """Job number -> status in the sweep's progress.json; `running` only while the sweep has not ended
    (a job still running in a finished sweep's file was killed)."""
    progress = read_progress(sweep_dir) or {}
    states = dict(progress.get("jobs") or {})
    return {k: v for k, v in states.items() if v != RUNNING or not progress.get("finished")}


def load_jobs(folders: Sequence[str | Path]) -> list[Job]:
    """Every training job under the folders (recursively), in job-number order, factors filled in. A job
    folder is named by its number in its sweep folder (hydra.sweep.subdir), as progress.json names it."""
    jobs = []
    for folder in folders:
        folder = Path(folder)
        if not folder.is_dir():
            raise ConfigError(f"sweep dir {folder} does not exist")
        found = [p.parent.parent for p in folder.rglob(".hydra/overrides.yaml")]
        states = {d: progress_states(d) for d in {p.parent for p in found}}
        jobs += [
            load_job(p, states[p.parent].get(p.name))
            for p in sorted(found, key=_natural)
            if _is_training_job(p)
        ]
    if not jobs:
        raise ConfigError(
            f"no training jobs (folders with .hydra/overrides.yaml) under {', '.join(map(str, folders))}"
        )
    assign_factors(jobs)
    return jobs


def _is_training_job(folder: Path) -> bool:
    """Evaluation jobs (task_name evaluate) sit in sweep dirs too; they are read by `load_evaluations`."""
    with open(folder / ".hydra" / "config.yaml") as f:
        return (yaml.safe_load(f) or {}).get("task_name") != "evaluate"


def _natural(path: Path) -> tuple:
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in path.parts)


def swept_factors(jobs: Sequence[Job]) -> list[str]:
    """Override keys whose value is not the same for every job, seed excluded, in first-seen order."""
    keys: list[str] = []
    for job in jobs:
        keys += [k for k in job.overrides if k not in keys and k not in NOT_A_FACTOR]
    return [k for k in keys if len({job.overrides.get(k, DEFAULT) for job in jobs}) > 1]


def assign_factors(jobs: Sequence[Job]) -> None:
    """Factors from the completed jobs: a failed job's own settings (lr=100) do not split the groups."""
    factors = swept_factors([j for j in jobs if j.ok] or jobs)
    for job in jobs:
        job.factors = {k: job.overrides.get(k, DEFAULT) for k in factors}


def group_label(factors: dict[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in factors.items()) or "all"


def groups(jobs: Sequence[Job]) -> dict[str, list[Job]]:
    """Completed jobs by group label, groups in first-seen order."""
    out: dict[str, list[Job]] = {}
    for job in jobs:
        if job.ok:
            out.setdefault(group_label(job.factors), []).append(job)
    return out


def _flat(node: Any, prefix: str = "") -> dict[str, Any]:
    """A nested mapping as {"a.b.c": leaf}."""
    if not isinstance(node, dict) or not node:
        return {prefix.rstrip("."): node}
    out: dict[str, Any] = {}
    for key, value in node.items():
        out |= _flat(value, f"{prefix}{key}.")
    return out


def differing_keys(a: Job, b: Job) -> list[str]:
    """Config keys (as written in `.hydra/config.yaml`) whose values differ between two jobs."""
    configs = []
    for job in (a, b):
        with open(job.path / ".hydra" / "config.yaml") as f:
            config = yaml.safe_load(f) or {}
        configs.append(_flat(config))
    keys = sorted(set(configs[0]) | set(configs[1]))
    return [
        k
        for k in keys
        if k.split(".")[0] not in UNHASHED_KEYS
        and configs[0].get(k, "<unset>") != configs[1].get(k, "<unset>")
    ]


def check_one_setting(grouped: dict[str, list[Job]]) -> None:
    """The seeds of a group must share one config (`config_hash`): jobs of two experiments that no swept
    factor tells apart would otherwise be pooled as seeds of one setting."""
    for label, members in grouped.items():
        first: dict[str, Job] = {}
        for job in members:
            first.setdefault(str(job.record.get("config_hash")), job)
        if len(first) > 1:
            a, b = list(first.values())[:2]
            keys = differing_keys(a, b)
            named = ", ".join(keys[:6]) + (f" and {len(keys) - 6} more" if len(keys) > 6 else "")
            raise ConfigError(
                f"jobs {a.path} and {b.path} (group {label}) were run with different configs, differing in "
                f"{named or 'config_hash ' + ' vs '.join(first)}, and no swept factor tells them apart: "
                "compare them in separate reports"
            )


def sweep_progress(folders: Sequence[str | Path], jobs: Sequence[Job]) -> list[dict[str, Any]]:
    """Per training sweep folder (one with `multirun.yaml`): jobs planned, finished, interrupted (told
    to stop), started without a record (running, or killed), not started. The plan comes from the
    sweep's `progress.json`, else from its `multirun.yaml`; `ended` is whether the sweep's process said
    it was done (None: no progress.json), `stopped` its progress.json's record of a signal that stopped
    it (with the command that resumes it).
    `pending`: the jobs still to come while it runs, `running` of them started.
    """
    out = []
    for folder in folders:
        for path in sorted(Path(folder).rglob("multirun.yaml"), key=_natural):
            config = OmegaConf.load(path)
            if config.get("task_name") == "evaluate":
                continue
            sweep_dir = path.parent.resolve()
            progress = read_progress(sweep_dir)
            planned = (progress or {}).get("planned") or planned_jobs(config)  # type: ignore[arg-type]
            members = [j for j in jobs if sweep_dir in j.path.parents and not j.assembled]
            interrupted = sum(j.status == INTERRUPTED for j in members)
            finished = sum(j.recorded for j in members) - interrupted
            not_started = None if planned is None else max(planned - len(members), 0)
            ended = None if progress is None else bool(progress.get("finished"))
            stopped = (progress or {}).get("stopped") if not ended else None
            running = sum(j.status == RUNNING for j in members)
            going = ended is False and not stopped
            out.append(
                {
                    "dir": str(sweep_dir),
                    "planned": planned,
                    "finished": finished,
                    "interrupted": interrupted,
                    "without_record": len(members) - finished - interrupted,
                    "not_started": not_started,
                    "missing": None if planned is None else max(planned - finished, 0),
                    "ended": ended,
                    "stopped": stopped,
                    "running": running,
                    "pending": running + (not_started or 0) if going else 0,
                }
            )
    return out


def load_evaluations(folders: Sequence[str | Path]) -> list[dict[str, Any]]:
    """Per-checkpoint results of every evaluation.json under the folders; for a checkpoint evaluated
    several times on the same frames (a T sweep) the one with the most samples is kept. Other logs
    (`data`) and a corruption of the frames make other frames."""
    best: dict[tuple[str, ...], dict[str, Any]] = {}
    for folder in folders:
        for path in sorted(Path(folder).rglob("evaluation.json")):
            record = json.loads(path.read_text())
            for result in record.get("checkpoints", []):
                frames = json.dumps([result.get("data"), result.get("corruption")], sort_keys=True)
                key = (result["checkpoint"], record["split"], frames)
                entry = result | {"split": record["split"], "samples": record["samples"], "source": str(path)}
                if key not in best or entry["samples"] > best[key]["samples"]:
                    best[key] = entry
    return list(best.values())
