# What every recorded-log source shares; each source file (udacity_sim, udacity_ch2, sully, comma,
# manifest) pulls this in and sets its reader, crop and split. Not a source on its own. Its training
# recipe (epochs, recalibration) is conf/data/recipe/<source>.yaml, which only train.py composes.
defaults:
  - _self_

_target_: bayesdrive.data.DrivingDataModule
_convert_: all
root: null            # the logs' folder: data.root=/path/to/logs
on_bad_frame: error   # error | skip (skip: a warning, and the list in <run>/data/skipped.json)
image_shape: [3, 66, 200]
color: rgb            # rgb | yuv network input
cache_dir: ${paths.cache_dir}
batch_size: 32
eval_batch_size: 100
num_workers: 0
seed: ${seed}
rebalance: false      # inverse-density sampling over curvature bins
holdout: null         # e.g. {camera: [left]}: train without these conditions, test on them
label_smoothing_s: 0.0  # > 0: train on the labels' centred moving average over this many s (val/test raw)
format: local         # local (memory-mapped cache) | litdata (LitData streaming; needs the `data` extra)
stream_dir: null      # litdata: where the optimised splits live (null: <cache_dir>/stream)
augment:
  _target_: bayesdrive.data.augment.Augment
  flip_p: 0.5
  brightness: 0.2
  contrast: 0.2
  hue: 0.03
  shadow_p: 0.3
  shift_px: 20        # lateral shift up to 20 columns, label corrected (docs/EXPERIMENTS.md, real roads)
  shift_curvature_per_px: 0.0005
source:
  _target_: bayesdrive.data.LogSource
  name: ???
  on_bad_frame: ${data.on_bad_frame}
  workers: 0          # decoding processes (0: min(8, cores)); once per cache entry
  chunk_frames: 1024  # frames a process decodes and writes at a time: the build's memory and resume step
  draft: false        # JPEG reduced-size decoding where the crop allows (faster; within docs/DATA.md's tolerance)
  vehicle: ${vehicle}
  reader: ???
  preprocess:
    _target_: bayesdrive.data.preprocess.Preprocess
    crop_top: 0         # sky rows
    crop_bottom: 0      # hood rows
    height: ${data.image_shape.1}
    width: ${data.image_shape.2}
  split:
    _target_: bayesdrive.data.splits.SplitSpec
    by: time          # drive | time (contiguous blocks of block_s, gap_s dropped between splits)
    ratios: [0.7, 0.15, 0.15]
    block_s: 20.0
    gap_s: 2.0
    seed: 0
    folds: 0          # k >= 3: blocked cross-validation over time, `fold` the test block (docs/DATA.md)
    fold: 0
