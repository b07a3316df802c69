# Learned noise: mean and log-variance, Gaussian NLL; beta > 0 is beta-NLL (Seitzer et al. 2022: 0.5).
# With dropout on top the variance splits into aleatoric and epistemic parts.
_target_: bayesdrive.methods.GaussianHead
beta: 0.0
