# gazeattn synth --config configs/confound/synth_clean.yaml   (docs/confound.md: the confounded-world positive control)
# The clean arm: no patch, the demo's world (its bytes are data/demo's: the same seed and config).
# The three arms (synth_clean, synth_previous, synth_random) are configs/demo/synth.yaml's world, recordings
# and CIL files with only `out` and `confound` changed (tests/test_confound.py holds them to that): whole
# files rather than overlays, because `gazeattn drive` reads its synth config as one file (the town seed,
# camera, mount and the cue patch the closed loop draws). confound.cue: none | previous | random;
# confound.strength: the patch's opacity in [0, 1] (1: solid), the knob to tune on the raw agent alone.
out: data/confound/clean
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
confound:
  cue: none
  strength: 1.0
