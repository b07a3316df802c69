# No conformal intervals: the predictive's own (recalibrated) Gaussian intervals only.
# Schema, defaults and checks of every conformal option: bayesdrive.conformal.online.ConformalConfig.
kind: none
