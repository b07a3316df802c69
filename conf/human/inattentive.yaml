# The expert looking away about every 10 s for 1.5 s on average, holding the last command meanwhile.
defaults:
  - expert
  - _self_
name: inattentive
lapse_rate_hz: 0.1
lapse_s: 1.5
