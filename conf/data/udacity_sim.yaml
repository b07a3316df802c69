# Udacity simulator logs: driving_log.csv (+ IMG/), 320x160, steering normalised to [-1, 1] (+ = right).
defaults:
  - log_source
  - _self_

label_smoothing_s: 1.0  # keyboard taps: train on the 1 s moving average (val/test raw; docs/DATA.md)
augment:
  shift_px: 0           # the lateral shift did not help on the simulator sample (docs/EXPERIMENTS.md)

source:
  name: udacity_sim
  reader:
    _target_: bayesdrive.data.readers.UdacitySim
    root: ${data.root}
    cameras: [center]   # add left, right for the side cameras
    correction: 0.2     # normalised steering added toward the road's centre for side cameras
    hz: 10.0
  preprocess:
    crop_top: 60        # sky rows
    crop_bottom: 25     # hood rows
