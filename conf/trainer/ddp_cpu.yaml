# Two CPU processes on gloo: the whole DDP path on any machine, e.g.
# `OMP_NUM_THREADS=1 python train.py trainer=ddp_cpu debug=fast`.
defaults:
  - default
accelerator: cpu
devices: 2
num_nodes: 1
strategy:
  _target_: bayesdrive.distributed.HydraDDPStrategy
  process_group_backend: gloo
  find_unused_parameters: false
