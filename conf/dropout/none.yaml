# Deterministic baseline: T = 1, variance 0.
kind: none
keep_prob:
  conv: 0.9
  fc: 0.5
