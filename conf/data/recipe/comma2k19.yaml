# @package _global_
# The training recipe of data=comma2k19 (train.py only): that of recorded logs.
defaults:
  - real_logs
