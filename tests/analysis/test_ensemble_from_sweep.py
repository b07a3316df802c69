"""`analysis ensemble`: a sweep's seeds assembled from their saved predictions, written as its own group."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from planted import write_job

from bayesdrive.analysis.__main__ import main
from bayesdrive.analysis.jobs import load_jobs, sweep_progress
from bayesdrive.metrics import split_metrics

FRAMES = 40


def _job(root: Path, num: int, kind: str, seed: int, lr: float = 1e-3, status: str = "completed") -> Path:
    folder = write_job(root / str(num), [f"dropout={kind}", f"seed={seed}"], status=status, seed=seed)
    config = {"task_name": "train", "seed": seed, "dropout": {"kind": kind}, "model": {"lr": lr}}
    (folder / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
    rng = np.random.default_rng(100 * num + seed)
    target = np.random.default_rng(7).normal(size=FRAMES)  # the same frames for every job
    for split in ("val", "test"):
        (folder / "predictions").mkdir(exist_ok=True)
        np.savez(
            folder / "predictions" / f"{split}.npz",
            index=np.arange(FRAMES),
            target=target,
            mean=target + rng.normal(0, 0.5, FRAMES),
            var=rng.uniform(0.1, 1.0, FRAMES),
        )
    return folder


def _sweep(root: Path) -> Path:
    for num, (kind, seed) in enumerate(
        [("spatial", 0), ("spatial", 1), ("spatial", 2), ("element", 0), ("element", 1)]
    ):
        _job(root, num, kind, seed)
    return root


def test_assembled_mean_and_variance_are_the_members_mixture(tmp_path: Path, capsys) -> None:
    sweep = _sweep(tmp_path / "sweep")
    assert main(["ensemble", str(sweep), "--by", "dropout"]) == 0
    folder = sweep / "ensembles" / "0"
    assert "dropout=spatial" in capsys.readouterr().out
    members = [np.load(sweep / str(n) / "predictions" / "test.npz") for n in range(3)]
    means = np.stack([m["mean"] for m in members])
    var = np.mean([m["var"] for m in members], axis=0) + np.mean((means - means.mean(0)) ** 2, axis=0)
    saved = np.load(folder / "predictions" / "test.npz")
    np.testing.assert_allclose(saved["mean"], means.mean(0))
    np.testing.assert_allclose(saved["var"], var)
    record = json.loads((folder / "metrics.json").read_text())
    expected = split_metrics(members[0]["target"], means.mean(0), var)
    assert record["test"]["rmse"] == pytest.approx(expected["rmse"])
    assert record["test"]["nll"] == pytest.approx(expected["nll"])
    assert record["ensemble"]["seeds"] == [0, 1, 2] and record["seed"] is None


def test_the_ensemble_is_a_group_of_its_own_beside_its_members(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path / "sweep")
    main(["ensemble", str(sweep), "--by", "dropout"])
    labels = {", ".join(f"{k}={v}" for k, v in j.factors.items()) for j in load_jobs([sweep])}
    assert "dropout=spatial, ensemble=seeds" in labels and "dropout=element, ensemble=seeds" in labels
    assert main(["ensemble", str(sweep), "--by", "dropout"]) == 0  # again: earlier ensembles are not members
    assert sorted(p.name for p in (sweep / "ensembles").iterdir()) == ["0", "1"]
    (sweep / "multirun.yaml").write_text(
        yaml.safe_dump({"task_name": "train", "hydra": {"sweeper": {"n_trials": 5}}})
    )
    (progress,) = sweep_progress([sweep], load_jobs([sweep]))
    assert progress["finished"] == 5 and progress["missing"] == 0  # the sweep's own jobs only


def test_members_differing_in_more_than_the_seed_are_refused_naming_the_key(tmp_path: Path, capsys) -> None:
    sweep = tmp_path / "sweep"
    _job(sweep, 0, "spatial", 0)
    _job(sweep, 1, "spatial", 1, lr=0.01)
    assert main(["ensemble", str(sweep), "--by", "dropout"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: group dropout=spatial") and "model.lr" in err and len(err.splitlines()) == 1
    assert not (sweep / "ensembles").exists()


def test_fewer_than_two_completed_jobs_are_refused_and_nothing_is_written(tmp_path: Path, capsys) -> None:
    sweep = tmp_path / "sweep"
    _job(sweep, 0, "spatial", 0)
    _job(sweep, 1, "spatial", 1, status="failed")
    _job(sweep, 2, "element", 0)
    _job(sweep, 3, "element", 1)
    assert main(["ensemble", str(sweep), "--by", "dropout"]) == 2
    assert "has 1 completed job; an ensemble needs >= 2" in capsys.readouterr().err
    assert not (sweep / "ensembles").exists()
