# s = clip(kappa * sigma / sqrt(var_unit), 0, 1): grows with the predictive standard deviation.
defaults:
  - variance
  - _self_
share: sigma
