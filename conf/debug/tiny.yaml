# @package _global_
# debug=fast with a network a few kilobytes large and no novelty scorer: a pipeline check (plumbing, not
# learning) in about two seconds. The FC layers keep the paper's four names, so `novelty=default` on top
# fits the scorers at their default layers.
defaults:
  - fast
  - override /novelty: none

data:
  image_shape: [3, 53, 64]
model:
  net:
    conv_channels: [4, 4, 4, 4, 4]
    fc_widths: [16, 8, 8, 8]
