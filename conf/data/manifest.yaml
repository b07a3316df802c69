# A generic CSV or Parquet manifest: image path, label (label_kind), optional timestamp, drive and tags.
defaults:
  - log_source
  - _self_

source:
  name: manifest
  reader:
    _target_: bayesdrive.data.readers.Manifest
    root: ${data.root}  # the manifest file, or a folder with manifest.csv / manifest.parquet
    image_column: image
    label_column: label
    label_kind: curvature   # curvature | wheel_angle_rad | wheel_angle_deg | normalised (+ = left)
    sign: 1.0
    timestamp_column: null  # seconds
    drive_column: null
    tag_columns: []
    hz: 20.0
