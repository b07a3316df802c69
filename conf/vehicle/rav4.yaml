# Toyota RAV4 (comma2k19's chunks 1-2, dongle b0c9d2329ad1606b): wheelbase 2.65 m, steering ratio 16.88
# (openpilot's values).
_target_: bayesdrive.data.vehicle.Vehicle
name: rav4
steering_ratio: 16.88
wheelbase_m: 2.65
max_wheel_angle_deg: 30.0
