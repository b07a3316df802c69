# The expert reacting 0.5 s late; looking 0.5 s ahead, only the lane corrections come late.
defaults:
  - expert
  - _self_
name: delayed
reaction_s: 0.5
preview_s: 0.5
