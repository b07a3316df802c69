# The built-in world with every condition: road types, time of day, weather, shadows, a vehicle ahead,
# camera height and pitch jitter, drawn per frame; mostly the easy ones. Tags feed per-condition metrics.
defaults:
  - synthetic
  - _self_

source:
  conditions:
    road: {rural: 0.6, highway: 0.25, unmarked: 0.15}
    time: {day: 0.8, dusk: 0.12, night: 0.08}
    weather: {clear: 0.8, rain: 0.1, fog: 0.1}
    shadows: 0.2        # probability per frame
    vehicle_ahead: 0.15
  camera_jitter: {height_m: 0.05, pitch_deg: 0.5}   # standard deviations per frame
