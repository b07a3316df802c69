"""A Lightning `WandbLogger` configured from the Hydra job: group, run name, job type and mode.

Every job of one sweep shares a group (the sweep folder), so seeds and settings of a sweep cluster
together in W&B; the run name is the job's own overrides (`dropout=spatial,seed=3`). Offline runs are
written inside the job folder, next to `metrics.json`.
"""

from __future__ import annotations

import logging
import netrc
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.utilities import rank_zero_info
from omegaconf import OmegaConf

from bayesdrive.errors import ConfigError

log = logging.getLogger(__name__)

MODES = ("online", "offline", "disabled")
DEFAULT_HOST = "https://api.wandb.ai"
NAME_EXCLUDE = ("hydra", "logger", "callbacks", "paths")


def api_key_configured() -> bool:
    """True when W&B credentials exist (env var or netrc entry for the W&B host); never reads them out."""
    if os.environ.get("WANDB_API_KEY") or os.environ.get("WANDB_IDENTITY_TOKEN_FILE"):
        return True
    host = urlsplit(os.environ.get("WANDB_BASE_URL", DEFAULT_HOST)).hostname or ""
    path = Path(os.environ.get("NETRC", Path.home() / ".netrc"))
    try:
        return path.is_file() and netrc.netrc(path).authenticators(host) is not None
    except (netrc.NetrcParseError, OSError):
        return False


def resolve_mode(mode: str | None = None) -> tuple[str, str]:
    """(mode, reason): the config's mode, else WANDB_MODE, else online with credentials, else offline."""
    if mode:
        return mode, "set by logger.wandb.mode"
    env = os.environ.get("WANDB_MODE", "").strip().lower()
    if not env:
        os.environ.pop("WANDB_MODE", None)  # wandb rejects an empty WANDB_MODE
    else:
        aliases = {"dryrun": "offline", "run": "online"}
        return aliases.get(env, env), "set by WANDB_MODE"
    if api_key_configured():
        return "online", "an API key is configured"
    return "offline", "no API key is configured"


def _hydra() -> Any | None:
    return HydraConfig.get() if HydraConfig.initialized() else None


def _group_folder(output_dir: Path) -> Path:
    """The sweep folder in a multirun (the job folder minus its subdir), else the run folder."""
    hydra_cfg = _hydra()
    if hydra_cfg is not None and hydra_cfg.mode == RunMode.MULTIRUN:
        depth = len(Path(str(hydra_cfg.sweep.subdir)).parts)
        if output_dir.parts[-depth:] == Path(str(hydra_cfg.sweep.subdir)).parts:
            return output_dir.parents[depth - 1]
    return output_dir


def _group_name(task_name: str, folder: Path) -> str:
    return f"{task_name}-{'_'.join(folder.parts[-2:])}"[:128]


def run_group(output_dir: str | os.PathLike, task_name: str) -> str:
    """`<task>-<parent>_<folder>` of the sweep folder (multirun) or run folder: shared by a sweep's jobs."""
    folder = _group_folder(Path(output_dir).resolve())
    return _group_name(task_name, folder)


def sweep_group(sweep_dir: str | os.PathLike) -> str:
    """The group a finished sweep's jobs logged to: read from one of their W&B runs, else derived."""
    from bayesdrive.tracking.offline import read_offline_run

    for path in sorted(Path(sweep_dir).glob("*/wandb/*run-*/run-*.wandb"))[:1]:
        return read_offline_run(path, wait_s=0).group
    task_name = "train"
    for config in sorted(Path(sweep_dir).glob("*/.hydra/config.yaml"))[:1]:
        task_name = str(OmegaConf.load(config).get("task_name", task_name))
    return _group_name(task_name, Path(sweep_dir).resolve())


def _excluded(override: str, exclude: Sequence[str]) -> bool:
    key = override.split("=", 1)[0].lstrip("+~")
    return any(key == e or key.startswith(f"{e}.") for e in exclude)


def run_name(overrides: Sequence[str] | None = None, exclude: Sequence[str] = NAME_EXCLUDE) -> str:
    """The job's own overrides joined by commas (`dropout=spatial,seed=3`); `defaults` when there are none."""
    if overrides is None:
        hydra_cfg = _hydra()
        overrides = list(hydra_cfg.overrides.task) if hydra_cfg is not None else []
    kept = [o for o in overrides if not _excluded(o, exclude)]
    return ",".join(kept) or "defaults"


def pick_job_type(explicit: str | None, training: bool = True, trial: Any = None) -> str:
    """`search` inside an Optuna trial, `eval` for a job that does not train, else `train`."""
    if explicit:
        return explicit
    if trial:
        return "search"
    return "train" if training else "eval"


def finish_stale_run() -> None:
    """Close a run an earlier job in this process left open, so this job gets its own run."""
    import wandb

    if wandb.run is not None:
        log.warning("W&B: closing run %s left open by an earlier job", wandb.run.id)
        wandb.finish(exit_code=1)


def wandb_logger(
    save_dir: str,
    task_name: str = "train",
    project: str = "bayesdrive",
    entity: str | None = None,
    group: str | None = None,
    name: str | None = None,
    job_type: str | None = None,
    tags: Sequence[str] = (),
    mode: str | None = None,
    log_model: bool | str = False,
    name_exclude: Sequence[str] = NAME_EXCLUDE,
    training: bool = True,
    trial: Any = None,
    **kwargs: Any,
) -> WandbLogger:
    """A `WandbLogger` writing under `save_dir/wandb`; null group/name/job_type/mode are derived."""
    resolved, reason = resolve_mode(mode)
    if resolved not in MODES:
        raise ConfigError(f"logger.wandb.mode must be one of {', '.join(MODES)}, got {resolved!r}")
    group = group or run_group(save_dir, task_name)
    sync = f"; upload later with `wandb sync {Path(save_dir) / 'wandb'}/offline-run-*`"
    rank_zero_info(f"W&B: {resolved} ({reason}); group {group}{sync if resolved == 'offline' else ''}")
    if resolved != "disabled":
        finish_stale_run()
    Path(save_dir).mkdir(parents=True, exist_ok=True)
    return WandbLogger(
        save_dir=save_dir,
        project=project,
        entity=entity,
        group=group,
        name=name or run_name(exclude=name_exclude),
        job_type=pick_job_type(job_type, training, trial),
        tags=[str(t) for t in tags],
        mode=resolved,
        log_model=log_model,
        **kwargs,
    )
