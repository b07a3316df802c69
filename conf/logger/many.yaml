# Every logger at once: CSV, TensorBoard and W&B.
defaults:
  - csv
  - tensorboard
  - wandb
