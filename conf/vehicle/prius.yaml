# Toyota Prius (4th generation): wheelbase 2.70 m, steering ratio about 15.7 (openpilot's value).
_target_: bayesdrive.data.vehicle.Vehicle
name: prius
steering_ratio: 15.74
wheelbase_m: 2.70
max_wheel_angle_deg: 30.0
