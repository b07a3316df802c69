# Udacity Challenge 2 logs (interpolated.csv per drive, or the evaluation layout), 640x480, Lincoln MKZ.
defaults:
  - log_source
  - override /vehicle@_global_.vehicle: mkz
  - _self_

source:
  name: udacity_ch2
  reader:
    _target_: bayesdrive.data.readers.UdacityCh2
    root: ${data.root}
    cameras: [center]
    correction: 0.1     # steering-wheel rad toward the road's centre for side cameras
  preprocess:
    crop_top: 240       # sky rows
    crop_bottom: 40     # hood rows
