# s = 1 where the novelty rule (p-value of `score` <= delta) or the conformal rule (half-width at `level`
# > tolerance) hands over: the novelty score sees an unfamiliar road before the first error, the interval
# widens after errors. Needs a checkpoint with a novelty scorer and conformal intervals (aci here).
defaults:
  - conformal
  - _self_
share: either
delta: 0.05                # 0 and tolerance inf: never hands over (network only)
score: gmm_conditions      # one of the checkpoint's novelty scores (its scorer's names, docs/NOVELTY.md)
