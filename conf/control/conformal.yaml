# s = 1 where the online conformal interval of the network's command is wider than `tolerance`, else 0.
# Labels: the person's command of each frame (the log's curvature on a replay, the simulated human's in
# the closed loop), arriving conformal.delay frames late. Another tracker: conformal=split|dtaci|pid.
defaults:
  - variance
  - override /conformal@_global_.conformal: aci
  - _self_
share: conformal
tolerance: 0.01            # 1/m: about half the synthetic world's RMS curvature (0.02 1/m)
level: 0.95                # coverage of the interval; one of conformal.levels
