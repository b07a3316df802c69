"""`hydra/launcher=slurm`: hydra-submitit-launcher on SLURM, refused submissions as one line."""
