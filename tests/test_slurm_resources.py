"""`hydra/launcher=slurm` asks SLURM for what the trainer uses: no GPU for a CPU trainer, its devices for a
GPU one, and CPUs for the task's process and its data-loader workers (no cluster needed)."""

from __future__ import annotations

import pytest

from conftest import hydra_compose
from hydra_plugins.bayesdrive_slurm_launcher.resources import GPU_TASK_CPUS, slurm_cpus, slurm_gpus


def launcher(*overrides: str):
    return hydra_compose("hydra/launcher=slurm", *overrides).hydra.launcher


@pytest.mark.parametrize(
    ("overrides", "tasks", "gpus", "cpus"),
    [
        ((), 1, None, 1),  # the default CPU trainer: no GRES request at all
        (("trainer=ddp_cpu",), 2, None, 1),
        (("trainer=cpu", "data.num_workers=3"), 1, None, 4),
        (("trainer=gpu",), 1, 1, GPU_TASK_CPUS),
        (("trainer=gpu", "trainer.devices=4"), 4, 4, GPU_TASK_CPUS),
        (("trainer=dgx", "data.num_workers=12"), 8, 8, 13),
    ],
)
def test_the_request_follows_the_trainer(overrides: tuple[str, ...], tasks: int, gpus, cpus: int) -> None:
    cfg = launcher(*overrides)
    assert (cfg.tasks_per_node, cfg.gpus_per_node, cfg.cpus_per_task) == (tasks, gpus, cpus)


def test_explicit_launcher_values_still_win() -> None:
    cfg = launcher("trainer=gpu", "hydra.launcher.gpus_per_node=2", "hydra.launcher.cpus_per_task=3")
    assert (cfg.gpus_per_node, cfg.cpus_per_task) == (2, 3)


def test_device_lists_count_their_devices() -> None:
    assert slurm_gpus("gpu", [0, 2]) == 2 and slurm_gpus("CPU", 4) is None
    assert slurm_cpus("cpu", None) == 1 and slurm_cpus("cuda", 0) == GPU_TASK_CPUS
