"""Experiment tracking with W&B: a configured logger, a callback for figures and tables, sweep reports."""

from bayesdrive.tracking.callback import WandbTracking, finish_runs, record_summary
from bayesdrive.tracking.offline import OfflineRun, offline_runs, read_offline_run
from bayesdrive.tracking.report import build_report, log_report, report_spec
from bayesdrive.tracking.wandb_logger import resolve_mode, run_group, run_name, sweep_group, wandb_logger

__all__ = [
    "OfflineRun",
    "WandbTracking",
    "build_report",
    "finish_runs",
    "log_report",
    "offline_runs",
    "read_offline_run",
    "record_summary",
    "report_spec",
    "resolve_mode",
    "run_group",
    "run_name",
    "sweep_group",
    "wandb_logger",
]
