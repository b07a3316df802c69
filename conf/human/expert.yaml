# Ground truth: road curvature plus lane feedback, on time, no noise, never looks away.
_target_: bayesdrive.control.SimulatedHuman
name: expert
noise_std: 0.0        # 1/m per step
reaction_s: 0.0
lapse_rate_hz: 0.0
lapse_s: 1.0
preview_s: 0.0
