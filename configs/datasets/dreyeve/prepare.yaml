# gazeattn prepare --config configs/datasets/dreyeve/prepare.yaml [--workers 8] [--shard i/n]
# DR(eye)VE (Palazzi et al.) as it ships, in data/dreyeve: <root>/01 ... <root>/74, each video_garmin.avi +
# video_saliency.avi (or frames/ + saliency_fix/) and speed_course_coord.txt.
# The cache at the paper's sizes (448x448 full frames and maps, 112x112 coarse clips), as configs/paper's, in
# data/dreyeve/gaze_cache. Commands: left/right/follow derived from the per-frame speed and course
# (docs/datasets.md), so the intention branches train.
root: data/dreyeve
cache: data/dreyeve/gaze_cache
reader: dreyeve
# SCOUT's split (1-34 train, 35-37 val, 38-74 test): the validation the plateau schedule and the best
# checkpoint need. Without `splits` the reader keeps the authors' 01-37 train / 38-74 test, which has no val.
splits:
  train: ["*"]
  val: [dreyeve_35, dreyeve_36, dreyeve_37]
  test: ["dreyeve_3[89]", "dreyeve_[4-7][0-9]"]
full_size: 448
coarse_size: 112
sigma: 16.0          # full-size pixels (used where gaze is projected: DReyeVR; the map data sets give their maps)
window: 12           # 25 fixation slots per frame
flow_scale: 10.0     # batch flow = pixels / 10
compression: lzf
workers: 8
