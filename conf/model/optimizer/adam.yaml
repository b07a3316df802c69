# The default: on the built-in world, SGD (lr 0.005, momentum 0.9) had not left the predict-zero baseline
# after 250 steps even without dropout, where Adam reached a fifth of it (docs/EXPERIMENTS.md).
_target_: torch.optim.Adam
_partial_: true
lr: 0.001
weight_decay: 0.0
# One kernel over all parameters: on CPU torch's default is a per-tensor loop, 3-6x slower for this
# network's 3.2M parameters (docs/PERFORMANCE.md); same update up to float rounding.
fused: true
