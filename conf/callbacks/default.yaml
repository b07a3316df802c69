defaults:
  - model_checkpoint
  - lr_monitor
  - rich_progress_bar
  - _self_
