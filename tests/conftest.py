"""Shared fixtures: a private frame cache, and configs composed through Hydra's compose API."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

import bayesdrive.config  # noqa: F401  (registers the structured-config schemas)

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"
# A tiny world and short run: the whole pipeline in a few seconds on one core.
TINY = ("debug=fast", "mc.precision=fp32")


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


@pytest.fixture
def make_config(tmp_path: Path) -> Callable[..., DictConfig]:
    def make(*overrides: str, output_dir: Path | None = None, tiny: bool = True) -> DictConfig:
        return compose_config([*(TINY if tiny else ()), *overrides], output_dir or tmp_path)

    return make


from services import postgres_url, slurm_cluster  # noqa: E402, F401  (service fixtures: tests/services.py)
