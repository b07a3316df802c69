# DDP on N GPUs per machine, one process per GPU: `python train.py trainer=ddp trainer.devices=4`.
# Several machines: trainer.num_nodes=2 (under SLURM with hydra/launcher=submitit_slurm, see
# docs/DISTRIBUTED.md). data.batch_size is per GPU, so one optimiser step sees
# data.batch_size x devices x num_nodes frames; scale model.optimizer.lr with it (docs/DISTRIBUTED.md).
defaults:
  - default
accelerator: gpu
devices: 2
num_nodes: 1
deterministic: false
strategy:
  _target_: bayesdrive.distributed.HydraDDPStrategy
  process_group_backend: nccl
  find_unused_parameters: false
  gradient_as_bucket_view: true
