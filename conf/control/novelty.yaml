# s = 1 where the frame's novelty p-value (its distance-aware feature score ranked among the checkpoint's
# validation frames', docs/NOVELTY.md) is <= delta, else 0: on familiar frames it hands over at rate at
# most delta. Needs a checkpoint with a novelty scorer (train.py fits one by default).
defaults:
  - variance
  - _self_
share: novelty
delta: 0.05                # 0: never hands over (network only)
score: gmm_conditions      # one of the checkpoint's novelty scores (its scorer's names, docs/NOVELTY.md)
