# The paper's rule: s = clip(kappa * Var / var_unit, 0, 1); u = (1 - s) u_net + s u_human.
kappa: 1.0                 # 0: network only; inf: human only (1: s = 1 once Var = var_unit)
share: variance            # variance | sigma | smooth
var_unit: null             # (1/m)^2; null: the network's label_scale^2 (kappa then has no unit)
net_feedback: true         # the network's curvature plus lane feedback on the simulator's offset/heading
feedback:                  # lane feedback of human and network: e'' + 2 zeta omega_n e' + omega_n^2 e = 0
  omega_n: 1.0
  zeta: 0.9
intervention:              # an intervention: s > threshold for more than `steps` steps
  threshold: 0.5
  steps: 10
