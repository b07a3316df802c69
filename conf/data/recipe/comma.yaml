# @package _global_
# The training recipe of data=comma (train.py only): that of recorded logs.
defaults:
  - real_logs
