# @package _global_
# The training recipe of data=udacity_ch2 (train.py only): that of recorded logs.
defaults:
  - real_logs
