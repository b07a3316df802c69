# @package _global_
# Training length and schedule for recorded logs of a few thousand frames (docs/EXPERIMENTS.md, "Real
# roads"): the recipe of every log source (the files beside it named after one); train.py composes it,
# command-line values still win (trainer.max_epochs=...).
trainer:
  max_epochs: 20
mc:
  recalibration: tau   # the raw MC intervals are too narrow on recorded logs (docs/EXPERIMENTS.md, calibration)
