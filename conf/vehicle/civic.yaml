# Honda Civic 2016 (comma2k19's chunks 3-10): wheelbase 2.70 m, steering ratio 15.38 (openpilot's values).
_target_: bayesdrive.data.vehicle.Vehicle
name: civic
steering_ratio: 15.38
wheelbase_m: 2.70
max_wheel_angle_deg: 30.0
