# The submitit code path of hydra/launcher=slurm (pickled jobs, job arrays, .submitit/ logs) on this machine,
# through submitit's local executor. One task per job: Lightning starts the DDP ranks itself, so
# trainer=ddp_cpu works here: `python train.py -m hydra/launcher=slurm_local trainer=ddp_cpu debug=fast`.
defaults:
  - submitit_local

timeout_min: 60
nodes: 1
tasks_per_node: 1
gpus_per_node: 0
