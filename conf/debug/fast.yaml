# @package _global_
# A few batches of a tiny world: checks the whole pipeline in seconds.
defaults:
  - override /callbacks: none
  - override /logger: none

data:
  source:
    train_drives: 2
    val_drives: 1
    test_drives: 1
    frames_per_drive: 16
    frame_spacing_m: 6.0
mc:
  samples: 4
  val_samples: 2
trainer:
  max_epochs: 1
  enable_progress_bar: false
