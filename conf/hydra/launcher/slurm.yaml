# SLURM through hydra-submitit-launcher (its `submitit_slurm` schema, with the settings below):
# `python train.py -m hydra/launcher=slurm trainer=dgx ckpt_path=last ...`.
# One SLURM task per device, so Lightning's SLURMEnvironment starts no processes of its own; nodes, tasks,
# GPUs and CPUs follow the trainer (hydra_plugins/bayesdrive_slurm_launcher/resources.py): a CPU trainer
# asks for no GPU and 1 + data.num_workers CPUs per task, a GPU trainer for trainer.devices GPUs and at
# least 8 CPUs per task. A job that hits its time limit is requeued up to max_num_timeout times, a
# preempted one always; with `ckpt_path=last` the requeued job resumes from <job dir>/checkpoints/last.ckpt.
# Partition, account etc.: hydra.launcher.partition=... (docs/DISTRIBUTED.md).
_target_: hydra_plugins.bayesdrive_slurm_launcher.launcher.SlurmLauncher
defaults:
  - submitit_slurm

timeout_min: 240
nodes: ${oc.select:trainer.num_nodes,1}
tasks_per_node: ${oc.select:trainer.devices,1}
gpus_per_node: ${bayesdrive.slurm_gpus:${oc.select:trainer.accelerator,cpu},${oc.select:trainer.devices,1}}
cpus_per_task: ${bayesdrive.slurm_cpus:${oc.select:trainer.accelerator,cpu},${oc.select:data.num_workers,0}}
signal_delay_s: 120
max_num_timeout: 3
