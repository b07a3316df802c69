# A deep ensemble of M members trained in one job as one batched network (grouped convolutions, batched
# matmuls). `head` is each member's method: mc_dropout (point members) or a gaussian_head (noise head).
# With dropout=none the members are deterministic and the predictive is over the members alone.
_target_: bayesdrive.methods.Ensemble
members: 5
head:
  _target_: bayesdrive.methods.MCDropout
