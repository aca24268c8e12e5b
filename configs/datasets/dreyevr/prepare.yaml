# gazeattn prepare --config configs/datasets/dreyevr/prepare.yaml [--workers 8] [--shard i/n]
# DReyeVR recordings (VR eye tracking in CARLA) as it ships, in data/dreyevr: <root>/<recording>/recorder.txt
# (show_recorder_file_info.py -a) and the frames of one synchronised replay.
# The cache at the paper's sizes (448x448 full frames and maps, 112x112 coarse clips), as configs/paper's, in
# data/dreyevr/gaze_cache. Commands: left/right/follow derived from the ego vehicle's transforms in the dump.
root: data/dreyevr
cache: data/dreyevr/gaze_cache
reader: dreyevr
# DReyeVR has no split of its own: name the recording folders so these patterns find the held-out ones
# (episode names are dreyevr_<folder>).
splits:
  train: ["*"]
  val: ["dreyevr_*val*"]
  test: ["dreyevr_*test*"]
# reader_options (docs/datasets.md): width, height, fov of the replay camera where the dump carries no config,
# drivers_seat_cm for dumps before March 2022.
reader_options: {}
full_size: 448
coarse_size: 112
sigma: 16.0          # full-size pixels (used where gaze is projected: DReyeVR; the map data sets give their maps)
window: 12           # 25 fixation slots per frame
flow_scale: 10.0     # batch flow = pixels / 10
compression: lzf
workers: 8
