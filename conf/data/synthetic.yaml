# The built-in procedural world, rendered once per world seed and cached under paths.cache_dir.
_target_: bayesdrive.data.DrivingDataModule
image_shape: [3, 66, 200]
cache_dir: ${paths.cache_dir}
batch_size: 32
eval_batch_size: 100
num_workers: 0
seed: ${seed}
color: rgb        # rgb | yuv network input
augment: null     # e.g. the augment block of data/udacity_sim.yaml
rebalance: false  # inverse-density sampling over curvature bins
holdout: null     # e.g. {time: [night], weather: [fog]}: train without them, test on them (metrics.json `ood`)
format: local     # local (memory-mapped cache) | litdata (LitData streaming; needs the `data` extra)
stream_dir: null  # litdata: where the optimised splits live (null: <cache_dir>/stream)
source:
  _target_: bayesdrive.data.SyntheticSource
  _convert_: all
  train_drives: 20
  val_drives: 3
  test_drives: 3
  frames_per_drive: 100
  frame_spacing_m: 2.0
  height: ${data.image_shape.1}
  width: ${data.image_shape.2}
  seed: 0   # the world; `seed` (init, masks, order) does not change it
  # Per-frame condition mix and camera jitter; null: the plain world (rural road, clear day).
  # data=synthetic_conditions sets the default mix of every road type, time of day and weather.
  conditions: null
  camera_jitter: null
