# Main config of `python train.py`. Groups mirror src/bayesdrive; see README.md for a tour.
defaults:
  - train_schema
  - _self_
  - dropout: spatial
  - method: mc_dropout   # the uncertainty method: mc_dropout, gaussian_head, evidential, mixture, ensemble
  - conformal: none      # intervals of the test pass along the drive: none, split, aci, dtaci, pid
  - novelty: default     # distance-aware novelty scores fitted after training: default, none
  - model: steering
  - vehicle: generic   # before data: a data config may override it (udacity_ch2 -> mkz)
  - trainer: cpu       # before the data's recipe, which sets the training length (data/recipe)
  - data: synthetic
  # The data source's training recipe (conf/data/recipe/<source>.yaml: epochs, recalibration), for
  # training only: evaluate.py and drive.py read the same data configs without it.
  - optional data/recipe@_global_: ${data}
  - logger: csv
  - callbacks: default
  - paths: default
  - hydra: default
  - experiment: null
  - hparams_search: null   # Optuna search: hparams_search=steering (docs/SEARCH.md)
  - debug: null

task_name: train
seed: 0
# Returned to sweepers (Optuna); "<split>/<metric>" of metrics.json.
optimized_metric: val/rmse
# Resume or evaluate from a checkpoint: a path, or `last` (the run dir's checkpoints/last.ckpt).
ckpt_path: null
train: true
test: true

# mc: the MC-dropout sampler and variance map (samples, val_samples, chunk, precision, channels_last,
# algorithm, compile, tau_inv, recalibration). Defaults and meanings live once, in bayesdrive.config.MCConfig;
# override as mc.samples=100 or mc.recalibration=tau.
