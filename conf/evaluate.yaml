# Main config of `python evaluate.py ckpt=...`: T and kappa curves of trained checkpoints, no retraining.
# On logs a checkpoint never saw: `python evaluate.py ckpt=RUN data=udacity_ch2 data.root=OTHER split=all`
# (their metrics, and the variance's AUROC for them against the checkpoint's own test frames).
defaults:
  - paths: default
  - hydra: default
  - vehicle: generic   # of the other logs' labels; a data config may override it (udacity_ch2 -> mkz)
  - data: null         # null: the checkpoint's own data and split
  - _self_

task_name: evaluate
# A .ckpt file, a training job dir (its best checkpoint) or a sweep dir (every completed job in it).
ckpt: ???
split: test          # val | test | all (every frame; with data= only)
preprocess: checkpoint  # with data=: crop rows of the checkpoint (same camera) | data (another camera)
seed: 0              # seeds the MC masks (with split, batch and block) and the simulated human

mc:
  samples: 100       # T_max: one draw per checkpoint; every T in t_grid up to it is a prefix of it
  t_grid: [1, 2, 3, 5, 10, 20, 30, 50, 100]
  block: 10          # passes per seeded block: draws of any T share their first samples
  chunk: 512
  precision: fp32    # fixed by default so evaluations compare across machines
  channels_last: false
  cache: true        # reuse and extend the draw cached under ${paths.cache_dir}/mc-samples

# Shared control u = (1 - s) u_net + s u_human, s = clip(kappa * Var, 0, 1); kappa in m^2 (Var in 1/m^2).
kappa: [0, 100, 300, 1000, 3000, 10000, 30000, 100000, 300000, 1000000]
human:               # simulated human: ground truth of reaction_s ago plus Gaussian noise (1/m)
  noise_std: 0.002
  reaction_s: 0.3

hydra:
  run:
    dir: outputs/evaluations/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: outputs/evaluations/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
