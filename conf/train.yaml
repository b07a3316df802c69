# Main config of `python train.py`. Groups mirror src/bayesdrive; see README.md for a tour.
defaults:
  - train_schema
  - _self_
  - dropout: spatial
  - model: steering
  - vehicle: generic   # before data: a data config may override it (udacity_ch2 -> mkz)
  - trainer: cpu       # before data: a log source's recipe sets the training length (data/recipe)
  - data: synthetic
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

mc:
  samples: 50        # T for validate/test/predict
  val_samples: 10    # T for the per-epoch validation inside fit (loss curve, checkpointing)
  chunk: 512         # frames per batched forward (bounds memory)
  tau_inv: 0.0       # homoscedastic noise variance added to the MC variance (1/m^2)
  recalibration: none  # none | tau | scale | isotonic: fitted on the final validation (metrics/recalibration.py)
  precision: auto    # auto | fp32 | bf16 | fp16 (auto: bf16 where the hardware has it)
  channels_last: true
  method: auto       # auto | batched | factored (auto: factored conv2 where conv dropout is per channel)
  compile: false     # torch.compile the sampler (pays a one-off compile per input shape)
