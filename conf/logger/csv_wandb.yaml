# CSV (zero-setup metrics.csv) and W&B together.
defaults:
  - csv
  - wandb
