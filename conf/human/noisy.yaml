# The expert with Gaussian command noise.
defaults:
  - expert
  - _self_
name: noisy
noise_std: 0.003
