import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from bayesdrive.config import check_renamed, upgrade_run_config, validate
from bayesdrive.errors import ConfigError
from conftest import hydra_compose

ROOT = Path(__file__).resolve().parents[1]
RENAMED_LINE = "error: mc.method was renamed mc.algorithm"


@pytest.mark.parametrize("kind", ["element", "spatial", "gaussian", "gaussian_spatial", "none"])
def test_every_dropout_option_composes_with_the_paper_keep_probabilities(make_config, kind: str) -> None:
    cfg = make_config(f"dropout={kind}", tiny=False)
    validate(cfg)
    assert cfg.model.net.dropout_kind == kind
    assert (cfg.model.net.keep_prob_conv, cfg.model.net.keep_prob_fc) == (0.9, 0.5)


def test_paper_experiment_keeps_the_papers_settings_and_the_recipe(make_config) -> None:
    cfg = make_config("experiment=paper", tiny=False)
    default = make_config(tiny=False)
    assert cfg.dropout.kind == "spatial" and cfg.mc.samples == 50
    assert (cfg.dropout.keep_prob.conv, cfg.dropout.keep_prob.fc) == (0.9, 0.5)
    assert cfg.model.optimizer == default.model.optimizer and cfg.dropout.warmup_steps > 0
    assert cfg.trainer.max_epochs == default.trainer.max_epochs  # the data source's recipe
    literal = make_config("experiment=paper_literal", tiny=False)
    assert literal.model.optimizer._target_ == "torch.optim.SGD" and literal.dropout.warmup_steps == 0
    assert literal.trainer.max_epochs == 20 and literal.mc.samples == 50


def test_range_errors_name_the_key(make_config) -> None:
    cfg = make_config()
    cfg.dropout.keep_prob.fc = 1.2
    with pytest.raises(ConfigError, match=r"dropout.keep_prob.fc must be in \(0, 1\], got 1.2"):
        validate(cfg)


def test_unknown_keys_are_rejected_by_the_schema(make_config) -> None:
    cfg = make_config()
    with pytest.raises(Exception, match="sample"):
        OmegaConf.update(cfg, "mc.sample", 3, merge=True)


@pytest.mark.parametrize(
    "override",
    ["mc.method=batched", "+mc.method=batched", "++mc.method=x", "hydra.sweeper.params.mc.method=a,b"],
)
def test_an_override_of_a_renamed_key_names_the_new_key(override: str) -> None:
    with pytest.raises(ConfigError, match="^mc.method was renamed mc.algorithm$"):
        check_renamed(["debug=fast", override])
    check_renamed(["mc.algorithm=batched", "method=mixture", "mc.recalibration=tau"])  # the new keys pass


def test_an_old_run_config_reads_with_the_new_names() -> None:
    old = {"seed": 0, "mc": {"method": "batched", "samples": 5}, "model": {"mc": {"method": "batched"}}}
    new = upgrade_run_config(old)
    assert new["mc"] == {"algorithm": "batched", "samples": 5}
    assert new["model"]["mc"] == {"algorithm": "batched"}
    assert upgrade_run_config({"seed": 1, "model": None}) == {"seed": 1, "model": None}


def test_an_old_run_config_gains_later_keys_at_the_values_the_code_then_used() -> None:
    model = {"_target_": "bayesdrive.models.SteeringModule", "seed": 0}
    assert upgrade_run_config({"model": model})["model"] == model | {
        "dropout_warmup_steps": 0,
        "channels_last": False,
    }
    today = model | {"dropout_warmup_steps": 250, "channels_last": True}
    assert upgrade_run_config({"model": dict(today)})["model"] == today  # saved values are kept


def _app(*args: str) -> subprocess.CompletedProcess:
    env = os.environ | {"OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "0"}
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize(
    "args",
    [
        ("train.py", "mc.method=batched", "debug=fast"),
        ("evaluate.py", "ckpt=x", "mc.method=batched"),
        ("drive.py", "mc.method=batched"),
    ],
)
def test_each_app_refuses_a_renamed_key_in_one_line(args: tuple[str, ...], tmp_path: Path) -> None:
    proc = _app(*args, f"hydra.run.dir={tmp_path}")
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == [RENAMED_LINE]
    assert not (tmp_path / "metrics.json").exists()  # refused before any job ran


def test_a_sweep_file_with_a_renamed_key_is_refused_before_its_first_job(tmp_path: Path) -> None:
    (tmp_path / "conf" / "sweep").mkdir(parents=True)
    (tmp_path / "conf" / "sweep" / "old_names.yaml").write_text(
        "# @package _global_\nhydra:\n  mode: MULTIRUN\n  sweeper:\n    params:\n"
        "      mc.method: batched,factored\n"
    )
    sweep = tmp_path / "sweep"
    proc = _app(
        "train.py",
        f"--config-dir={tmp_path / 'conf'}",
        "+sweep=old_names",
        "debug=fast",
        f"hydra.sweep.dir={sweep}",
    )
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == [RENAMED_LINE]
    assert not list(sweep.glob("*/metrics.json"))


LOG_SOURCES = sorted(
    p.stem for p in (ROOT / "conf" / "data").glob("*.yaml") if "- log_source" in p.read_text()
)


@pytest.mark.parametrize("source", LOG_SOURCES)
def test_a_log_sources_recipe_reaches_training_only(source: str) -> None:
    """train.py composes conf/data/recipe/<source>.yaml; evaluate.py and drive.py read the same data
    config without it, so their schemas hold no training keys."""
    args = (f"data={source}", "data.root=logs")
    train = hydra_compose(*args)
    assert train.trainer.max_epochs == (10 if source == "udacity_sim" else 20)
    assert train.mc.recalibration == "tau"
    for app in ("evaluate", "drive"):
        cfg = hydra_compose(*args, "ckpt=x.ckpt", config_name=app)
        assert cfg.data.source.name == source and "trainer" not in cfg
        assert "recalibration" not in cfg.mc and "val_samples" not in cfg.mc


def test_the_built_in_world_has_no_recipe() -> None:
    assert LOG_SOURCES and "synthetic" not in LOG_SOURCES
    cfg = hydra_compose()
    assert (cfg.trainer.max_epochs, cfg.mc.recalibration) == (6, "none")  # trainer/cpu and the schema


@pytest.mark.parametrize("override", ["mc.recalibration=tau", "trainer.max_epochs=3", "mc.val_samples=5"])
def test_evaluate_refuses_training_keys(override: str) -> None:
    with pytest.raises(ConfigCompositionException, match=override.split("=")[0]):
        hydra_compose("ckpt=x.ckpt", override, config_name="evaluate")
