# @package _global_
# The training recipe of data=udacity_sim (train.py only): that of the simulator's logs.
defaults:
  - simulator_logs
