# The paper's optimiser.
_target_: torch.optim.SGD
_partial_: true
lr: 0.005
momentum: 0.9
weight_decay: 0.0
nesterov: true
