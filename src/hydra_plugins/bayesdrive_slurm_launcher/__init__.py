"""`hydra/launcher=slurm`: hydra-submitit-launcher on SLURM, refused submissions as one line, the GPU and
CPU request derived from the trainer (`resources`)."""

from hydra_plugins.bayesdrive_slurm_launcher.resources import register_resolvers

register_resolvers()
