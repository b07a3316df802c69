"""DDP: trainer configs, child-rank commands, and real 2-rank gloo runs (single, multirun, submitit)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import hydra
import numpy as np
import pytest
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf, open_dict

import bayesdrive.config  # noqa: F401  (registers the schema the configs extend)
from bayesdrive import distributed
from bayesdrive.apps.train import trainer_precision
from bayesdrive.distributed import HydraDDPStrategy, JobLauncher
from conftest import hydra_compose

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "train.py"
# 15 frames per val/test split: odd, so a 2-rank DistributedSampler pads one duplicate; batches of 4 frames.
TINY_DDP = ("debug=fast", "mc.precision=fp32", "data.source.frames_per_drive=15", "data.eval_batch_size=4")
SPLIT_FRAMES = 15


def _run_app(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """`python train.py <args>` in `cwd`, one thread per rank, failing the test with the app's output."""
    env = os.environ | {"OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    env.pop(distributed.ENTRY_ENV, None)
    done = subprocess.run(
        [sys.executable, str(APP), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


def _record(job_dir: Path) -> dict:
    return json.loads((job_dir / "metrics.json").read_text())


def _assert_metrics_equal(a: dict, b: dict, rtol: float = 1e-5) -> None:
    """Same keys, same values within float tolerance (records hold null for NaN and infinities)."""
    assert a.keys() == b.keys()
    for key, x in a.items():
        y = b[key]
        assert (x is None and y is None) or y == pytest.approx(x, rel=rtol, abs=1e-12), (key, x, y)


# ---- configs ---------------------------------------------------------------------------------------------
def test_ddp_cpu_builds_a_two_process_gloo_trainer(make_config) -> None:
    cfg = make_config("trainer=ddp_cpu")
    precision = trainer_precision(cfg.trainer.precision, cfg.trainer.accelerator)
    trainer = hydra.utils.instantiate(
        cfg.trainer, logger=False, enable_checkpointing=False, precision=precision
    )
    assert isinstance(trainer.strategy, HydraDDPStrategy)
    assert trainer.strategy.process_group_backend == "gloo"
    assert (trainer.world_size, trainer.num_devices, trainer.num_nodes) == (2, 2, 1)
    assert type(trainer.strategy.launcher) is JobLauncher


@pytest.mark.parametrize(("choice", "devices", "precision"), [("ddp", 2, "auto"), ("dgx", 8, "16-mixed")])
def test_gpu_trainer_configs_resolve(make_config, choice: str, devices: int, precision: str) -> None:
    """No GPU here: check the resolved values and build the strategy object on its own."""
    trainer = make_config(f"trainer={choice}", "trainer.num_nodes=2").trainer
    assert (trainer.accelerator, trainer.devices, trainer.num_nodes) == ("gpu", devices, 2)
    assert trainer.precision == precision
    strategy = hydra.utils.instantiate(trainer.strategy)
    assert isinstance(strategy, HydraDDPStrategy) and strategy.process_group_backend == "nccl"


def test_slurm_launcher_follows_the_trainer() -> None:
    cfg = hydra_compose("hydra/launcher=slurm", "trainer=dgx", "trainer.num_nodes=2")
    launcher = OmegaConf.to_container(cfg.hydra.launcher, resolve=True)
    assert (launcher["nodes"], launcher["tasks_per_node"], launcher["gpus_per_node"]) == (2, 8, 8)
    assert launcher["max_num_timeout"] >= 1 and launcher["timeout_min"] > 0
    built = hydra.utils.instantiate(cfg.hydra.launcher)
    assert type(built).__name__ == "SlurmLauncher" and built.params["tasks_per_node"] == 8


# ---- child ranks -----------------------------------------------------------------------------------------
def test_child_rank_runs_only_its_own_job(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    cfg = hydra_compose("dropout=element", "trainer=ddp_cpu", "seed=3")
    job_dir = tmp_path / "sweep" / "1"
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(job_dir)
        cfg.hydra.overrides.hydra = ["hydra.mode=MULTIRUN"]
    HydraConfig().set_config(cfg)
    monkeypatch.setenv(distributed.ENTRY_ENV, str(APP))

    command, cwd = distributed.child_command(local_rank=1)
    assert command[:2] == [sys.executable, str(APP)] and cwd == cfg.hydra.runtime.cwd
    assert not {"-m", "--multirun", "hydra.mode=MULTIRUN"} & set(command)
    args = [a for a in command[2:] if not a.startswith("--config-")]
    parsed = {o.key_or_group: o.value() for o in OverridesParser.create().parse_overrides(args)}
    expected = {"dropout": "element", "trainer": "ddp_cpu", "seed": 3}
    assert {k: parsed[k] for k in expected} == expected
    assert parsed["hydra.run.dir"] == str(job_dir) and parsed["hydra.output_subdir"] is None
    assert f"--config-path={ROOT / 'conf'}" in command


def test_finish_job_waits_for_children_and_restores_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    from lightning.fabric.plugins.environments import LightningEnvironment

    for key in distributed.DDP_ENV:
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setattr(distributed, "child_command", lambda rank: ([sys.executable, "-c", "pass"], None))
    launcher = JobLauncher(LightningEnvironment(), num_processes=2, num_nodes=1)
    launcher._call_children_scripts()
    assert os.environ["WORLD_SIZE"] == "2" and len(launcher.procs) == 1
    distributed.finish_job()
    assert not any(key in os.environ for key in distributed.DDP_ENV)
    assert launcher.procs == [] and JobLauncher.launched == []


# ---- real 2-rank runs ------------------------------------------------------------------------------------
@pytest.mark.slow
def test_two_rank_run_equals_one_rank_evaluation_of_its_checkpoint(tmp_path: Path) -> None:
    """dropout=none: a deterministic net, so the split metrics may not depend on the rank count at all."""
    ddp = _run_app("trainer=ddp_cpu", "dropout=none", *TINY_DDP, cwd=tmp_path)
    (run_dir,) = (tmp_path / "outputs" / "runs").glob("*/*")  # one run dir, not one per rank
    assert [p.parent for p in tmp_path.rglob(".hydra")] == [run_dir]
    assert not list(run_dir.glob("*rank*")) and not list(run_dir.glob("*process*"))
    assert ddp.stdout.count("status=completed") == 1  # only rank 0 prints the report
    trained = _record(run_dir)
    assert trained["status"] == "completed" and Path(trained["checkpoint"]).is_file()
    for split in ("val", "test"):
        index = np.load(run_dir / "predictions" / f"{split}.npz")["index"]
        assert trained[split]["n"] == len(np.unique(index)) == len(index) == SPLIT_FRAMES

    _run_app(
        "trainer=cpu",
        "dropout=none",
        *TINY_DDP,
        "train=false",
        f'ckpt_path="{trained["checkpoint"]}"',
        f"hydra.run.dir={tmp_path / 'eval'}",
        cwd=tmp_path,
    )
    evaluated = _record(tmp_path / "eval")
    for split in ("val", "test"):
        _assert_metrics_equal(trained[split], evaluated[split])
        _assert_metrics_equal(trained["baselines"][split], evaluated["baselines"][split])
        a, b = (np.load(d / "predictions" / f"{split}.npz") for d in (run_dir, tmp_path / "eval"))
        np.testing.assert_array_equal(a["index"], b["index"])
        np.testing.assert_allclose(a["mean"], b["mean"], rtol=1e-5, atol=1e-9)


@pytest.mark.slow
def test_multirun_with_ddp_runs_each_job_once(tmp_path: Path) -> None:
    _run_app("-m", "dropout=spatial,element", "trainer=ddp_cpu", *TINY_DDP, cwd=tmp_path)
    assert not (tmp_path / "outputs" / "runs").exists()  # no child rank started a run of its own
    (sweep,) = (tmp_path / "outputs" / "multirun").glob("*/*")
    jobs = sorted(p.name for p in sweep.iterdir() if p.is_dir())
    assert jobs == ["0", "1"]
    kinds = [_record(sweep / j)["dropout"] for j in jobs]
    assert kinds == ["spatial", "element"]
    for j in jobs:
        record = _record(sweep / j)
        assert record["status"] == "completed" and record["val"]["n"] == record["test"]["n"] == SPLIT_FRAMES


@pytest.mark.slow
def test_submitit_launcher_runs_a_ddp_job(tmp_path: Path) -> None:
    _run_app("-m", "hydra/launcher=slurm_local", "trainer=ddp_cpu", *TINY_DDP, cwd=tmp_path)
    (sweep,) = (tmp_path / "outputs" / "multirun").glob("*/*")
    assert sorted(p.name for p in sweep.iterdir() if p.is_dir()) == [".submitit", "0"]
    record = _record(sweep / "0")
    assert record["status"] == "completed" and record["test"]["n"] == SPLIT_FRAMES
    assert list((sweep / ".submitit").rglob("*_result.pkl"))  # the job really went through submitit
