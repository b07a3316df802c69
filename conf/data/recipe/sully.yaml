# @package _global_
# The training recipe of data=sully (train.py only): that of recorded logs.
defaults:
  - real_logs
