# @package _global_
# T from checkpoints, not retrained (an evaluate.py sweep): one job per T, all reading the same cached
# draw of each checkpoint (keyed by checkpoint, data, split and seed), so the sweep costs one draw.
#   python evaluate.py -m +sweep=mc_samples ckpt=<checkpoint, job dir or sweep dir>
# A single `python evaluate.py ckpt=...` already gives the whole T curve from prefixes of one draw.
ckpt: ???   # evaluate.py only: composing this sweep into train.py fails here instead of retraining

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      mc.samples: 1,2,5,10,20,50,100
