# comma2k19: <route>/<segment>/video.hevc (1164x874, 20 Hz) + global_pose/frame_times and
# processed_log/CAN/steering_angle/{t,value} (deg, ~100 Hz). Chunks 1-2 are a Toyota RAV4 (dongle
# b0c9d2329ad1606b: vehicle=rav4), 3-10 the Civic: one vehicle per run, so point data.root at one car.
defaults:
  - log_source
  - override /vehicle@_global_.vehicle: civic
  - _self_

source:
  name: comma2k19
  reader:
    _target_: bayesdrive.data.readers.Comma2k19
    root: ${data.root}
    sign: 1.0
    max_gap_s: 0.1      # a frame further than this from every CAN steering sample is bad
  preprocess:
    # The camera's principal point is row 437 (f = 910 px): 310 rows off the top leave ~8 deg above the
    # horizon for hills and pitch; 180 off the bottom keep the road from ~4.5 m ahead (at ~1.3 m camera
    # height) and drop the hood. The 1164x384 rows kept have the 200:66 aspect of the network input.
    crop_top: 310       # sky rows
    crop_bottom: 180    # hood rows
  split:
    by: time
    block_s: 60.0       # one-minute blocks of a route (a segment's length) go whole to one split
