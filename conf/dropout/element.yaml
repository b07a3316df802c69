# Bernoulli mask per activation, inverted scaling 1/p.
kind: element
keep_prob:
  conv: 0.9
  fc: 0.5
