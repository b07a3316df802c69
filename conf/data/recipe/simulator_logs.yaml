# @package _global_
# Simulator logs of several thousand frames (docs/EXPERIMENTS.md, "Real roads"): 10 epochs keep a job on the
# shared 8,036-frame sample under 10 minutes on a 2-core CPU.
trainer:
  max_epochs: 10
mc:
  recalibration: tau   # the raw MC intervals are too narrow on recorded logs (docs/EXPERIMENTS.md, calibration)
