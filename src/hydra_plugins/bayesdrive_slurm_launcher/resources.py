"""What a SLURM task asks for, derived from the trainer it runs (`conf/hydra/launcher/slurm.yaml`).

GPUs follow the trainer's accelerator: `trainer.devices` of them on a GPU trainer, none on a CPU one (a
request for GPUs on a CPU partition is refused by sbatch: "Invalid generic resource (gres)
specification"). CPUs follow what one task runs: its own process plus one per data-loader worker, and a
GPU task at least `GPU_TASK_CPUS` to keep its GPU fed. `hydra.launcher.gpus_per_node=...` and
`hydra.launcher.cpus_per_task=...` still override both.
"""

from __future__ import annotations

from typing import Any

from omegaconf import OmegaConf

GPU_TASK_CPUS = 8
RESOLVERS = ("bayesdrive.slurm_gpus", "bayesdrive.slurm_cpus")


def devices_count(devices: Any) -> int:
    """`trainer.devices` as a count: a number, or a list of device indices."""
    return len(devices) if isinstance(devices, list | tuple) else int(devices)


def _is_cpu(accelerator: Any) -> bool:
    return str(accelerator).lower() == "cpu"


def slurm_gpus(accelerator: Any, devices: Any) -> int | None:
    """GPUs per node: none (null, no GRES request) for a CPU trainer, else one per device."""
    return None if _is_cpu(accelerator) else devices_count(devices)


def slurm_cpus(accelerator: Any, num_workers: Any) -> int:
    """CPUs per task: the task's process and its data-loader workers; a GPU task at least GPU_TASK_CPUS."""
    cpus = 1 + max(0, int(num_workers or 0))
    return cpus if _is_cpu(accelerator) else max(cpus, GPU_TASK_CPUS)


def register_resolvers() -> None:
    """Register the resolvers once (Hydra imports the plugin's modules before it composes)."""
    for name, fn in zip(RESOLVERS, (slurm_gpus, slurm_cpus), strict=True):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)
