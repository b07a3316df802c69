# s = 1 - exp(-kappa * Var / var_unit): saturates softly instead of clipping.
defaults:
  - variance
  - _self_
share: smooth
