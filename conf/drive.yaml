# Main config of `python drive.py`: shared control in closed loop (task=episode) or on a log (task=replay).
# Groups: control (share rule: variance, sigma, smooth, conformal, novelty, either), conformal (its
# intervals: none, split, aci, dtaci, pid), human (expert, noisy, delayed, inattentive), vehicle
# (generic, mkz, prius), data (the log source of task=replay), logger (none, wandb), paths.
# Schema and range checks: bayesdrive.config.DriveConfig. See docs/CONTROL.md.
defaults:
  - drive_schema
  - _self_
  # before control: conf/control/conformal.yaml overrides it (Hydra applies a group file's override only
  # to a group listed earlier)
  - conformal: none   # the intervals of control.share=conformal (conf/control/conformal.yaml)
  - control: variance
  - human: noisy
  - vehicle: generic
  - data: synthetic
  - corruption: none  # task=replay: an image corruption of the log over a window (conf/corruption)
  - logger: none
  - paths: default
  - hydra: default

task_name: drive
task: episode      # episode | replay
seed: 0            # human noise and lapses, the perception's randomness, the look of the frames
# A trained checkpoint; null drives with the oracle perception (true curvature, synthetic variance).
ckpt: null

sim:
  hz: 20
  duration_s: 30
  speed_mps: 15
  max_wheel_rate_deg_s: 360   # steering wheel
  half_width_m: 2.5           # rendered road half-width
  departure_m: 1.0            # a lane departure is |offset| > this
  abort_m: 8.0                # the episode ends off the road
  road_seed: ${seed}
  image_size: [66, 200]       # of the oracle's frames; a checkpoint brings its own
  # [start time s, condition] (clear, night, fog): the mid-episode switch shows the hand-over.
  conditions: [[0, clear], [15, night]]

mc:                           # the network's MC-dropout sampler (bayesdrive.config.SamplerConfig)
  samples: 20                 # T passes per frame

perception:
  oracle:
    var: {clear: 1.0e-6, night: 4.0e-4, fog: 2.0e-4}   # (1/m)^2, reported and realised
    correlation_s: 1.0
    label_scale: 0.02         # sets var_unit for the oracle (the synthetic world's RMS curvature)

output:
  plot: true
  animation: true
  animation_every: 2          # keep every n-th frame
  animation_scale: 3

replay:
  split: test
  hz: null                    # null: from the log's time stamps
  kappas: [0, 0.1, 0.3, 1, 3, 10, 30, inf]
  # 1/m: rows of the conformal rule beside the kappa rows, wherever conformal.kind is set
  tolerances: [0.002, 0.005, 0.01, 0.02, 0.05]
  # rows of the novelty rule (p <= delta), wherever the replay reads p-values (control=novelty|either)
  deltas: [0.01, 0.05, 0.1]
  # mean human shares each rule the replay reads (kappa, conformal, novelty, either) is also set to
  shares: [0.05, 0.1, 0.2, 0.3]

hydra:
  callbacks:
    tradeoff:
      _target_: bayesdrive.control.tradeoff.TradeoffCallback
