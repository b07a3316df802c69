# Deterministic baseline: T = 1, variance 0.
kind: none
keep_prob:
  conv: 0.9
  fc: 0.5
# Dropout curriculum over the first optimiser steps: half of them without noise, then a linear ramp.
warmup_steps: 250
