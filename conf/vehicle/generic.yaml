# A mid-size car; labels of every log source become 1/R = tan(wheel_angle / steering_ratio) / wheelbase_m.
_target_: bayesdrive.data.vehicle.Vehicle
name: generic
steering_ratio: 15.0
wheelbase_m: 2.7
max_wheel_angle_deg: 25.0   # road-wheel angle of a normalised label of 1 (Udacity simulator)
