defaults:
  - _self_
  - optimizer: adam
  - scheduler: null   # model/scheduler=cosine | one_cycle: per-step warm-up, then decay

_target_: bayesdrive.models.SteeringModule
_convert_: all
seed: ${seed}
mc: ${mc}
method: ${method}
dropout_warmup_steps: ${dropout.warmup_steps}
channels_last: true   # train in NHWC (faster convolutions on CPU and GPU)

net:
  _target_: bayesdrive.models.SteeringNet
  input_shape: ${data.image_shape}
  conv_channels: [24, 36, 48, 64, 64]
  conv_strides: [2, 1, 2, 1, 2]
  kernel_size: 5
  fc_widths: [1164, 100, 50, 10]
  dropout_kind: ${dropout.kind}
  keep_prob_conv: ${dropout.keep_prob.conv}
  keep_prob_fc: ${dropout.keep_prob.fc}
  # Distance-preserving features for the novelty scores (docs/NOVELTY.md); a DDU-style run is
  # model.net.spectral_norm=3 model.net.residual=true. Off: the paper's network.
  spectral_norm: null   # c > 0: every hidden layer's weight rescaled to spectral norm c
  residual: false       # a projection shortcut around every hidden layer

scheduler: null
