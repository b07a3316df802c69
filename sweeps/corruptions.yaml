# @package _global_
# Image corruptions from checkpoints, not retrained (an evaluate.py sweep; docs/DATA.md, "Corruptions"):
# every family at severities 1-5 on the evaluated split, each job all checkpoints of `ckpt` (the seeds),
# and the clean frames (`none`, whose five jobs read one cached draw) that the table pairs them with.
#   python evaluate.py -m +sweep=corruptions ckpt=<sweep dir> hydra.sweep.dir=outputs/evaluations/corruptions
#   python evaluate.py -m +sweep=corruptions ckpt=<dir> data=udacity_ch2 data.root=OTHER split=all
#   python scripts/corruption_table.py outputs/evaluations/corruptions
# glass_blur (seconds a frame) is left out; add it on the command line: corruption=glass_blur,darken,...
ckpt: ???   # evaluate.py only: composing this sweep into train.py fails here instead of retraining

hydra:
  mode: MULTIRUN
  sweeper:
    params:   # the family first: it varies slowest, so a partial sweep has every severity of a family
      corruption: "none,darken,gamma,gaussian_noise,shot_noise,impulse_noise,speckle_noise,defocus_blur,\
        motion_blur,zoom_blur,gaussian_blur,snow,frost,fog,spatter,brightness,contrast,saturate,\
        elastic_transform,pixelate,jpeg_compression,weather_fog,weather_rain,weather_snow,weather_sun_flare,\
        weather_shadow"
      corruption.severity: range(1,6)
