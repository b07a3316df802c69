# No image corruption: the frames as recorded. `corruption=<name>` picks a family (docs/DATA.md,
# "Corruptions"; the names: bayesdrive.data.corruptions.NAMES), e.g.
#   python evaluate.py ckpt=RUN corruption=darken corruption.severity=3
# Schema, defaults and checks: bayesdrive.data.corruptions.CorruptionConfig.
name: none
severity: 3     # 1..5
seed: 0         # the corruption's random draws; each frame's own seed derives from it and the frame's ref
start_s: null   # a window [start_s, end_s) in seconds since each drive's first frame; null: every frame
end_s: null
