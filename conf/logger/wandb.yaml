# @package _global_
# Weights & Biases: one run per job, grouped by sweep. Online when an API key is configured, otherwise
# offline into <job dir>/wandb/offline-run-* (upload with `wandb sync`, see docs/TRACKING.md).
# A global package because the logger brings its callback (figures and predictions table per evaluation).
# drive.py and evaluate.py read project, entity and mode from here too (bayesdrive.tracking.jobs).
logger:
  wandb:
    _target_: bayesdrive.tracking.wandb_logger
    save_dir: ${paths.output_dir}
    task_name: ${task_name}
    project: bayesdrive
    entity: null
    group: null          # null: the sweep folder in a multirun, the run folder otherwise
    name: null           # null: the job's overrides, e.g. dropout=spatial,seed=3
    name_exclude: [hydra, logger, callbacks, paths]
    job_type: null       # null: search in an Optuna trial, eval when train=false, else train
    tags:
      - ${oc.select:dropout.kind,${task_name}}   # the app's name where there is no dropout (drive)
    mode: null           # online | offline | disabled; null: WANDB_MODE, else online with a key, else offline
    log_model: false     # true: upload checkpoints as artifacts at the end of training
    training: ${oc.select:train,false}
    trial: ${oc.select:trial,null}

callbacks:
  wandb_tracking:
    _target_: bayesdrive.tracking.WandbTracking
    figures: true
    table_rows: 200      # frames per predictions table (a seeded sample)
    dpi: 100
