# One-cycle (Smith & Topin 2019): the learning rate rises to max_lr over the first pct_start of the run's
# optimiser steps, then anneals far below the start; Adam's beta1 cycles the other way. Stepped every
# optimiser step (the module passes total_steps).
_target_: torch.optim.lr_scheduler.OneCycleLR
_partial_: true
max_lr: 0.003      # 3x the default Adam lr
pct_start: 0.3
