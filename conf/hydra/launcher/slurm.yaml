# SLURM through hydra-submitit-launcher (its `submitit_slurm` schema, with the settings below):
# `python train.py -m hydra/launcher=slurm trainer=dgx ckpt_path=last ...`.
# One SLURM task per GPU, so Lightning's SLURMEnvironment starts no processes of its own; nodes and tasks
# follow the trainer (set trainer.devices to a number). A job that hits its time limit is requeued up to
# max_num_timeout times, a preempted one always; with `ckpt_path=last` the requeued job resumes from
# <job dir>/checkpoints/last.ckpt. Partition, account etc.: hydra.launcher.partition=... (docs/DISTRIBUTED.md).
_target_: hydra_plugins.bayesdrive_slurm_launcher.launcher.SlurmLauncher
defaults:
  - submitit_slurm

timeout_min: 240
nodes: ${oc.select:trainer.num_nodes,1}
tasks_per_node: ${oc.select:trainer.devices,1}
gpus_per_node: ${oc.select:trainer.devices,1}
cpus_per_task: 8
signal_delay_s: 120
max_num_timeout: 3
