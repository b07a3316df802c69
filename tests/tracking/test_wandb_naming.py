"""Run naming, grouping, job type and mode selection of the W&B logger (no runs are created)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra.core.hydra_config import HydraConfig

from bayesdrive.tracking.wandb_logger import (
    api_key_configured,
    pick_job_type,
    resolve_mode,
    run_group,
    run_name,
    wandb_logger,
)


@pytest.fixture
def no_credentials(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    for var in ("WANDB_API_KEY", "WANDB_IDENTITY_TOKEN_FILE", "WANDB_MODE", "WANDB_BASE_URL"):
        monkeypatch.delenv(var, raising=False)
    netrc = tmp_path / "netrc"
    monkeypatch.setenv("NETRC", str(netrc))
    return netrc


def test_run_name_is_the_jobs_own_overrides() -> None:
    overrides = ["dropout=spatial", "seed=3", "logger=wandb", "hydra.sweep.dir=/x", "+paths.cache_dir=/c"]
    assert run_name(overrides) == "dropout=spatial,seed=3"
    assert run_name(["logger=csv_wandb"]) == "defaults"
    assert run_name(["trainer.max_epochs=2", "loggerx=1"], exclude=["trainer"]) == "loggerx=1"


def test_job_type_follows_the_job() -> None:
    assert pick_job_type(None) == "train"
    assert pick_job_type(None, training=False) == "eval"
    assert pick_job_type(None, trial={"number": 4}) == "search"
    assert pick_job_type("analysis", trial={"number": 4}) == "analysis"


def test_group_of_a_single_run_is_its_folder(tmp_path: Path) -> None:
    HydraConfig.instance().cfg = None  # outside a Hydra app
    folder = tmp_path / "2026-12-14" / "19-00-00-000001"
    assert run_group(folder, "train") == "train-2026-12-14_19-00-00-000001"


def test_mode_offline_without_a_key_online_with_one(no_credentials: Path, monkeypatch) -> None:
    assert not api_key_configured()
    assert resolve_mode() == ("offline", "no API key is configured")
    no_credentials.write_text("machine api.wandb.ai\n  login user\n  password not-a-real-key\n")
    assert api_key_configured()
    assert resolve_mode()[0] == "online"
    no_credentials.unlink()
    monkeypatch.setenv("WANDB_API_KEY", "x" * 40)
    assert resolve_mode()[0] == "online"
    monkeypatch.setenv("WANDB_MODE", "dryrun")
    assert resolve_mode() == ("offline", "set by WANDB_MODE")
    assert resolve_mode("disabled") == ("disabled", "set by logger.wandb.mode")


def test_netrc_for_another_host_is_no_key(no_credentials: Path, monkeypatch) -> None:
    no_credentials.write_text("machine example.com login u password p\n")
    assert not api_key_configured()
    monkeypatch.setenv("WANDB_BASE_URL", "https://example.com")
    assert api_key_configured()


def test_bad_mode_names_the_key(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="logger.wandb.mode"):
        wandb_logger(str(tmp_path), mode="sometimes")


def test_config_check_names_the_mode_key(make_config) -> None:
    from bayesdrive.config import validate
    from bayesdrive.errors import ConfigError

    with pytest.raises(ConfigError, match="logger.wandb.mode must be online, offline, disabled or null"):
        validate(make_config("logger=wandb", "logger.wandb.mode=sometimes"))
    validate(make_config("logger=csv_wandb", "logger.wandb.mode=offline"))
