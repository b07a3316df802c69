# The human of evaluate.py's kappa curve: the ground truth of 0.3 s ago plus Gaussian noise.
defaults:
  - expert
  - _self_
name: delayed_noisy
noise_std: 0.002
reaction_s: 0.3
