# Linear warm-up, then cosine decay, stepped every optimiser step (bayesdrive.models.schedules).
_target_: bayesdrive.models.schedules.warmup_cosine
_partial_: true
warmup: 0.05   # fraction of the run's optimiser steps
final: 0.02    # last learning rate, as a fraction of the optimizer's
