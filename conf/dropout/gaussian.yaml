# Multiplicative N(1, (1-p)/p) noise per activation.
kind: gaussian
keep_prob:
  conv: 0.9
  fc: 0.5
