# gazeattn synth --config configs/study/synth.yaml (the first stage of configs/study/pipeline.yaml, `make study`)
# The demo's synthetic world (configs/demo/synth.yaml: the same town seed, camera, mount, gaze recordings and
# evaluation files) with 4x its CoRL2017 training files: SeqTrain 240 files of 200 frames (48,000 frames, all
# Town01) and the demo's 6 held-out validation files after them, SeqVal 6 files (3 Town01, 3 Town02) as the
# demo's. The study trains its agents on the first 15, 60 and 240 of these files (DrivingDataModule's train_files: each smaller set inside the larger ones).
out: data/study
seed: 0
workers: 2
mount: {x: 1.0, z: 1.7, pitch: -3.0}
population:
  vehicles: [8, 15]
  pedestrians: [25, 45]
recordings:
  fps: 25
  width: 256
  height: 112
  fov: 90
  frames: 150
  red_start: 0.3   # share of each set's episodes that begin waiting at a red light
  sets:
    - {prefix: Town01_s01, town: Town01, subject: s01, episodes: 16}
    - {prefix: Town01_val_s01, town: Town01, subject: s01, episodes: 4}
    - {prefix: Town01_test_s02, town: Town01, subject: s02, episodes: 8}
  weathers: [ClearNoon, CloudyNoon, MidRainySunset, HardRainNoon, WetNoon, ClearSunset]
cil:
  fps: 10
  width: 200
  height: 88
  hires_width: 256
  hires_height: 112
  fov: 90
  frames_per_file: 200
  chunk_files: 4
  route_m: [150, 350]
  noise_rate: 0.1
  balance_turns: true   # every command well represented (as the demo's)
  train:
    - {town: Town01, files: 240}   # 48,000 frames: the study's largest size, 4x the demo's 12,000
    - {town: Town01, files: 6}     # 1,200 more, SeqTrain's last 6 files: the agents' validation (val_files: 6)
  val:
    - {town: Town01, files: 3}
    - {town: Town02, files: 3}
  weathers: [ClearNoon, CloudyNoon, MidRainySunset, HardRainNoon, WetNoon, ClearSunset]
