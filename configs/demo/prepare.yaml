# gazeattn prepare --config configs/demo/prepare.yaml
# The demo's gaze cache from the synthetic world's recordings (gazeattn synth --config configs/demo/synth.yaml):
# tiny gaze models, so full 64x64 and coarse 32x32; sigma scaled from the paper's 16 px at 448 (16 * 64 / 448).
root: data/demo
cache: data/demo/gaze_cache
reader: recording
splits:
  train: ["*"]
  val: ["*val*"]
  test: ["*test*"]
full_size: 64
coarse_size: 32
sigma: 2.3
window: 12
farneback:
  pyr_scale: 0.5
  levels: 2          # 64 px frames: two pyramid levels (16 px at the top)
  winsize: 9
  iterations: 3
  poly_n: 5
  poly_sigma: 1.1
  flags: 0
flow_scale: 2.0
compression: null    # tiny files: no filter, fastest reads
workers: 2
