# Main config of `python evaluate.py ckpt=...`: T and kappa curves of trained checkpoints, no retraining.
# On logs a checkpoint never saw: `python evaluate.py ckpt=RUN data=udacity_ch2 data.root=OTHER split=all`
# (their metrics, and the variance's AUROC for them against the checkpoint's own test frames).
# Schema and range checks: bayesdrive.config.EvaluateConfig.
defaults:
  - evaluate_schema
  - human: delayed_noisy   # the simulated human of the kappa curve (conf/human, as in drive.py)
  - paths: default
  - hydra: default
  - vehicle: generic   # of the other logs' labels; a data config may override it (udacity_ch2 -> mkz)
  - data: null         # null: the checkpoint's own data and split
  - conformal: none    # intervals along the split, calibrated on the checkpoint's validation frames
  - novelty: default   # fitted on the checkpoint's training frames where the checkpoint holds no scorer
  - corruption: none   # an image corruption of the evaluated frames (corruption=darken corruption.severity=3)
  - _self_

task_name: evaluate
# A .ckpt file, a training job dir (its best checkpoint) or a sweep dir (every completed job in it).
ckpt: ???
split: test          # val | test | all (every frame; with data= only)
preprocess: checkpoint  # with data=: crop rows of the checkpoint (same camera) | data (another camera)
seed: 0              # seeds the MC masks (with split, batch and block) and the simulated human

mc:                  # the sampler of every app (bayesdrive.config.SamplerConfig), plus:
  samples: 100       # T_max: one draw per checkpoint; every T in t_grid up to it is a prefix of it
  t_grid: [1, 2, 3, 5, 10, 20, 30, 50, 100]
  block: 10          # passes per seeded block: draws of any T share their first samples (each block
                     # reruns conv1 and conv2's partials: at T = 100 the draw takes 1.3-2x one call's time)
  precision: fp32    # fixed by default so evaluations compare across machines; the sampler that ran
  channels_last: false  # (auto resolved) is each checkpoint's `sampler` record and keys the draw cache
  cache: true        # reuse and extend the draw cached under ${paths.cache_dir}/mc-samples

# Shared control u = (1 - s) u_net + s u_human, s = clip(kappa * Var / label_scale^2, 0, 1): kappa is
# unitless, as control.kappa of drive.py (a kappa in m^2 is this one / label_scale^2; control/recorded.py).
kappa: [0, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100, 300]

hydra:
  run:
    dir: outputs/evaluations/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: outputs/evaluations/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
