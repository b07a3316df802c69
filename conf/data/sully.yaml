# Sully Chen's driving dataset: data.txt of '<file>.jpg <angle_deg>[,<date> <time>]', 455x256.
defaults:
  - log_source
  - _self_

source:
  name: sully
  reader:
    _target_: bayesdrive.data.readers.Sully
    root: ${data.root}
    index: data.txt
    sign: -1.0          # the dataset's positive angle turns right
    hz: 30.0
  preprocess:
    crop_top: 106       # sky rows
  split:
    block_s: 30.0
