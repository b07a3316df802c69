"""`python -m bayesdrive.analysis ensemble SWEEP_DIR --by dropout`: a finished sweep's seeds as ensembles.

Every group of completed jobs (one value of each `--by` key; default: the swept factors) becomes one
ensemble of its seeds, assembled from the jobs' saved predictions (`predictions/{val,test}.npz`): the
mixture of the members' predictive distributions, mean = mean of the members' means and variance =
variance of their means + mean of their (reported) variances. It is written as a job of its own
(`<out>/<n>/`: `metrics.json` with the same split metrics and curves, `predictions/`, `.hydra/` with the
override `ensemble=seeds`), so `compare` reads it as one more group beside its members'.
Members must differ in the seed only, and a group needs at least two of them; both are checked for every
group before anything is written.
"""

from __future__ import annotations

import hashlib
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bayesdrive.analysis.jobs import (
    ASSEMBLED,
    DEFAULT,
    Job,
    assign_factors,
    differing_keys,
    group_label,
    load_jobs,
)
from bayesdrive.errors import ConfigError
from bayesdrive.metrics import split_curves
from bayesdrive.metrics.recalibration import Recalibration
from bayesdrive.moments import mixture
from bayesdrive.records import atomic_write, atomic_write_json

SPLITS = ("val", "test")


def pooled(members: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The members' predictions of one split (same frames) as the predictive of their mixture."""
    index, target = members[0]["index"], members[0]["target"]
    for m in members[1:]:
        if not (np.array_equal(m["index"], index) and np.array_equal(m["target"], target)):
            raise ConfigError("ensemble members predicted different frames (index or target differ)")
    mean, aleatoric, epistemic = mixture(
        np.stack([m["mean"] for m in members]), np.stack([m["var"] for m in members])
    )
    return {"index": index, "target": target, "mean": mean, "var": aleatoric + epistemic}


def split_record(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """The split's metrics as a training job reports them (no recalibration on top of the members')."""
    target, mean, var = arrays["target"], arrays["mean"], arrays["var"]
    return Recalibration().metrics(target, mean, var) | {"tau_inv": 0.0, "n": int(len(target))}


def member_groups(jobs: Sequence[Job], by: Sequence[str] | None) -> dict[str, list[Job]]:
    """Completed jobs by their `by` override values (default: the swept factors)."""
    out: dict[str, list[Job]] = {}
    for job in jobs:
        if job.ok:
            keys = job.factors if by is None else {k: job.overrides.get(k, DEFAULT) for k in by}
            out.setdefault(group_label(keys), []).append(job)
    return out


def check_members(label: str, members: Sequence[Job]) -> None:
    if len(members) < 2:
        raise ConfigError(f"group {label} has {len(members)} completed job; an ensemble needs >= 2")
    for job in members[1:]:
        keys = differing_keys(members[0], job)
        if keys:
            raise ConfigError(
                f"group {label}: jobs {members[0].path} and {job.path} differ in {', '.join(keys[:6])}, "
                "not only the seed (name the key in --by to assemble one ensemble per value)"
            )
    for job in members:
        for split in SPLITS:
            if not (job.path / "predictions" / f"{split}.npz").is_file():
                raise ConfigError(f"job {job.path} has no predictions/{split}.npz")


def assemble(members: Sequence[Job]) -> tuple[dict[str, Any], dict[str, dict[str, np.ndarray]]]:
    """The ensemble's record and per-split predictions."""
    arrays = {}
    for split in SPLITS:
        loaded = [dict(np.load(j.path / "predictions" / f"{split}.npz")) for j in members]
        arrays[split] = pooled(loaded)
    first = members[0].record
    hashes = "".join(str(j.record.get("config_hash")) for j in members)
    record = {
        "status": "completed",
        "seed": None,
        "config_hash": hashlib.sha256(f"ensemble:{hashes}".encode()).hexdigest()[:12],
        "version": first.get("version"),
        "method": first.get("method"),  # the members' uncertainty method (None in records older than it)
        "dropout": first.get("dropout"),
        "ensemble": {
            "members": [str(j.path) for j in members],
            "seeds": [j.record.get("seed") for j in members],
        },
        **{split: split_record(a) for split, a in arrays.items()},
        "baselines": first.get("baselines", {}),
        "curves": {split: split_curves(a["target"], a["mean"], a["var"]) for split, a in arrays.items()},
        "runtime_s": float(sum(j.value("runtime_s") for j in members)),  # the members' training, summed
    }
    return record, arrays


def _write_yaml(path: Path, payload: Any) -> None:
    atomic_write(path, lambda f: f.write(yaml.safe_dump(payload, sort_keys=False).encode()))


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write(path, lambda f: f.write(buffer.getvalue()))


def write_ensemble(folder: Path, members: Sequence[Job]) -> dict[str, Any]:
    """One assembled ensemble as a job folder; metrics.json last, so a reader never sees it half done."""
    record, arrays = assemble(members)
    source = members[0].path / ".hydra"
    config = yaml.safe_load((source / "config.yaml").read_text()) or {}
    overrides = yaml.safe_load((source / "overrides.yaml").read_text()) or []
    overrides = [o for o in overrides if not str(o).lstrip("+").startswith("seed=")]
    _write_yaml(folder / ".hydra" / "config.yaml", config | {"ensemble": record["ensemble"]})
    _write_yaml(folder / ".hydra" / "overrides.yaml", [*overrides, "=".join(ASSEMBLED)])
    for split, a in arrays.items():
        _write_npz(folder / "predictions" / f"{split}.npz", a)
    atomic_write_json(folder / "metrics.json", record)
    return record


def ensembles(dirs: Sequence[Path], by: Sequence[str] | None, out: Path) -> dict[str, Path]:
    """Assemble every group's ensemble into `out/<n>`; all groups are checked before anything is written."""
    jobs = [j for j in load_jobs(dirs) if not j.assembled]  # not the ensembles of an earlier run
    assign_factors(jobs)
    grouped = member_groups(jobs, by)
    if not grouped:
        raise ConfigError(f"no completed jobs under {', '.join(map(str, dirs))}; an ensemble needs >= 2")
    for label, members in grouped.items():
        check_members(label, members)
    written = {}
    for n, (label, members) in enumerate(grouped.items()):
        write_ensemble(out / str(n), members)
        written[label] = out / str(n)
    return written
