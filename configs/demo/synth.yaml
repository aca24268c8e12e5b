# gazeattn synth --config configs/demo/synth.yaml
# The demo's data, small enough that the whole demo (gaze models + 15 agent runs) fits in ~20 min on 2 cores.
# Gaze recordings at 25 fps, 256x112, fov 90: Town01 16 train + 4 val + 8 held-out test episodes, 150 frames
# (6 s) each; all in Town01, as the paper's gaze data (Town02 appears only in the driving test set). Many short
# episodes rather than few long ones: each split sees more scenes and weathers for the same frames, and
# red_start puts 30% of every split's episodes at a red light (stratified), so no split is all 'traffic' or
# none by chance. Episode names carry the split for configs/demo/prepare.yaml (`*val*`, `*test*`).
# CIL: 10 fps, rgb 200x88 + rgb_hires 256x112 from the same camera; SeqTrain 66 files (Town01: 60 to train on,
# the last 6 the agents' validation), SeqVal 6 files (3 Town01, 3 Town02: the test split), 200 frames each.
out: data/demo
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
  balance_turns: true   # every command well represented: 16 uniform files held 2.8% left-turn frames
  train:
    - {town: Town01, files: 60}   # 12,000 frames: the agents beat the image-blind predictor (3,200 did not)
    - {town: Town01, files: 6}    # 1,200 more, SeqTrain's last 6 files: the agents' validation (val_files: 6)
  val:
    - {town: Town01, files: 3}
    - {town: Town02, files: 3}
  weathers: [ClearNoon, CloudyNoon, MidRainySunset, HardRainNoon, WetNoon, ClearSunset]
