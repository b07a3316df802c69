"""Shared fixtures: a private frame cache, configs composed through Hydra's compose API, small checkpoints."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

import bayesdrive.config  # noqa: F401  (registers the structured-config schemas)
from bayesdrive.control.tradeoff import AVERAGED

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"
# A tiny world, a network a few kilobytes large, a short run, no novelty scorer (conf/debug/tiny.yaml): the
# whole pipeline in about two seconds on one core. A plumbing check; learning is tested on its own world.
TINY = ("debug=tiny", "mc.precision=fp32")


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    os.environ["BAYESDRIVE_CACHE"] = str(tmp_path_factory.mktemp("frame-cache"))
    os.environ.setdefault("WANDB_MODE", "disabled")


def hydra_compose(*overrides: str, config_name: str = "train") -> DictConfig:
    """The app's config for `overrides`, its `hydra` node (launcher, sweeper, mode) included."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name, overrides=list(overrides), return_hydra_config=True)


def compose_config(overrides: Sequence[str], output_dir: Path, config_name: str = "train") -> DictConfig:
    """The config `python train.py <overrides>` would run, writing into `output_dir`."""
    cfg = hydra_compose(*overrides, config_name=config_name)
    HydraConfig().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.output_dir = str(output_dir)
        del cfg.hydra
    return cfg


def tiny_overrides(overrides: Sequence[str]) -> tuple[str, ...]:
    """TINY, with the default novelty scorers for a test about novelty (one that sets a `novelty.` key)."""
    keys = [o.lstrip("+~").split("=")[0] for o in overrides]
    about_novelty = any(k.startswith("novelty.") for k in keys) and "novelty" not in keys
    return (*TINY, "novelty=default") if about_novelty else TINY


@pytest.fixture
def make_config(tmp_path: Path) -> Callable[..., DictConfig]:
    def make(*overrides: str, output_dir: Path | None = None, tiny: bool = True) -> DictConfig:
        base = tiny_overrides(overrides) if tiny else ()
        return compose_config([*base, *overrides], output_dir or tmp_path)

    return make


@pytest.fixture(scope="session")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """The folder of a tiny trained job with a checkpoint (TINY, callbacks=model_checkpoint, `overrides`),
    trained once per session for each set of overrides and shared by every test that asks for it: read it,
    copy what a test changes. The folder is a job's inside a sweep folder of its own."""
    from bayesdrive.apps.train import train

    jobs: dict[tuple[str, ...], Path] = {}

    def job(*overrides: str) -> Path:
        if overrides not in jobs:
            folder = tmp_path_factory.mktemp("sweep") / "0"
            record = train(compose_config([*TINY, "callbacks=model_checkpoint", *overrides], folder))
            assert record["status"] == "completed" and record["checkpoint"]
            jobs[overrides] = folder
        return jobs[overrides]

    return job


@pytest.fixture(scope="session")
def trained_job(trained: Callable[..., Path]) -> Path:
    """The one shared trained job of the evaluate, conformal and checkpoint tests (seed 4)."""
    return trained("seed=4")


@pytest.fixture
def checkpoint(make_config, tmp_path: Path) -> Callable[..., Path]:
    """A checkpoint as training writes it (weights, run config, fitted tau) of the tiny untrained network;
    `calibration`: the final validation frames it keeps, which calibrate conformal intervals."""

    def make(*overrides: str, calibration: dict | None = None, name: str = "model.ckpt") -> Path:
        import torch
        from hydra.utils import instantiate
        from omegaconf import OmegaConf

        from bayesdrive.metrics.recalibration import Recalibration
        from bayesdrive.models.module import calibration_state

        cfg = make_config(*overrides)
        torch.manual_seed(0)
        module = instantiate(cfg.model)
        module.set_label_statistics(0.0, 0.02)
        module.recalibration = Recalibration("tau", tau_inv=1e-5)
        module.run_config = OmegaConf.to_container(cfg, resolve=True)
        state = {"state_dict": module.state_dict()}
        module.on_save_checkpoint(state)
        if calibration is not None:
            state["bayesdrive"]["calibration"] = calibration_state(calibration)
        path = tmp_path / name
        torch.save(state, path)
        return path

    return make


def write_episode_record(folder: Path, job: int, policy: str, rule: dict, seed: int, share: float) -> None:
    """A sweep job's episode record with every averaged metric 0 but the mean share: trade-off input."""
    metrics = dict.fromkeys(AVERAGED, 0.0) | {"mean_share": share, "time_to_first_departure_s": None}
    record = {"task": "episode", "policy": policy, "uncertainty": "total", "seed": seed} | rule
    (folder / str(job)).mkdir()
    (folder / str(job) / "metrics.json").write_text(json.dumps(record | {"episode": metrics}))


from services import postgres_url, slurm_cluster  # noqa: E402, F401  (service fixtures: tests/services.py)
