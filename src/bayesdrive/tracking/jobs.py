"""W&B runs of the jobs that are not training runs (`drive.py`): `logger=wandb` turns them on, as in training.

The run takes project, entity and mode from `logger.wandb` (conf/logger/wandb.yaml), and the group and
name that training runs get, so a sweep's drive jobs cluster like its training jobs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from bayesdrive.tracking.wandb_logger import finish_stale_run, resolve_mode, run_group, run_name


def log_job(cfg: DictConfig, record: dict[str, Any], out: Path) -> None:
    """A W&B run of the job with its numbers and media; nothing unless `logger=wandb`."""
    settings = OmegaConf.select(cfg, "logger.wandb")
    if settings is None:
        return
    import wandb

    mode, _ = resolve_mode(settings.get("mode"))
    finish_stale_run()
    run = wandb.init(
        project=str(settings.get("project", "bayesdrive")),
        entity=settings.get("entity"),
        mode=mode,
        dir=str(out),
        job_type=str(record.get("task", cfg.task_name)),
        group=run_group(out, str(cfg.task_name)),
        name=run_name(),
        config=OmegaConf.to_container(cfg, resolve=True),  # type: ignore[arg-type]
    )
    numbers = _numbers(record)
    run.log(numbers | _media(record, out))
    run.summary.update(numbers | {"status": record["status"]})
    run.finish()


def _numbers(record: dict[str, Any]) -> dict[str, float]:
    task = record.get("task", "job")
    numbers = {
        f"{task}/{k}": v
        for k, v in record.get("episode", {}).items()
        if isinstance(v, int | float) and math.isfinite(v)
    }
    for row in record.get("replay", []):
        kappa = "inf" if math.isinf(row["kappa"]) else f"{row['kappa']:g}"
        numbers |= {f"replay/kappa={kappa}/{k}": row[k] for k in ("rmse", "mae", "mean_share")}
    return numbers


def _media(record: dict[str, Any], out: Path) -> dict[str, Any]:
    import wandb

    files = record.get("files", {})
    media: dict[str, Any] = {}
    if "plot" in files:
        media["plot"] = wandb.Image(str(out / files["plot"]))
    if "animation" in files:
        media["animation"] = wandb.Video(str(out / files["animation"]), format="gif")
    return media
