# comma.ai 2016 research set: camera/<drive>.h5 (X, 20 Hz) + log/<drive>.h5 (steering_angle, cam1_ptr, 100 Hz).
defaults:
  - log_source
  - _self_

source:
  name: comma
  reader:
    _target_: bayesdrive.data.readers.Comma
    root: ${data.root}
    sign: 1.0
    hz: 20.0
  preprocess:
    crop_top: 60        # sky rows
    crop_bottom: 25     # hood rows
  split:
    by: drive
    block_s: 60.0
