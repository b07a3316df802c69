# @package _global_
# Kappa from checkpoints, not retrained (an evaluate.py sweep): the kappa curve for several simulated
# humans (noise in 1/m, reaction delay in s), all from one cached MC draw per checkpoint.
#   python evaluate.py -m +sweep=kappa ckpt=<checkpoint, job dir or sweep dir>
kappa: [0, 0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100, 300]   # unitless: Var / label_scale^2

ckpt: ???   # evaluate.py only: composing this sweep into train.py fails here instead of retraining

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      human.noise_std: 0.0,0.002,0.005
      human.reaction_s: 0.0,0.5
