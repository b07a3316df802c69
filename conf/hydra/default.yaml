# Every run and every sweep job gets its own folder under outputs/ (microsecond timestamps never collide).
run:
  dir: outputs/runs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
sweep:
  dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  subdir: ${hydra.job.num}
job:
  chdir: false
callbacks:
  # Before a multirun's first job: a sweep file's renamed key refused in one line (bayesdrive.config).
  renamed_keys:
    _target_: bayesdrive.config.RenamedKeys
  # After each job: wait for its DDP child ranks, close the process group (bayesdrive.distributed).
  ddp_cleanup:
    _target_: bayesdrive.distributed.DDPJobCleanup
  # A multirun's progress (jobs done / planned, failures, elapsed, ETA): one console line per finished job
  # and <sweep dir>/progress.json (bayesdrive.progress).
  progress:
    _target_: bayesdrive.progress.SweepProgress
