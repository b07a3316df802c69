# Lincoln MKZ of Udacity's Challenge 2 logs.
_target_: bayesdrive.data.vehicle.Vehicle
name: mkz
steering_ratio: 14.8
wheelbase_m: 2.8498
max_wheel_angle_deg: 25.0
