# The default: on the built-in world, SGD (lr 0.005, momentum 0.9) had not left the predict-zero baseline
# after 250 steps even without dropout, where Adam reached a fifth of it (docs/EXPERIMENTS.md).
_target_: torch.optim.Adam
_partial_: true
lr: 0.001
weight_decay: 0.0
