# The gaze data of every gaze fit: clips of the prepared gaze cache (paper values: 16-frame clips, 112 crops,
# batch 16, every 5th frame evaluated). The model config picks the domains; the size overlay gives the cache.
data:
  class_path: GazeDataModule
  init_args:
    domains: rgb
    clip_length: 16
    crop_size: 112
    batch_size: 16
    num_workers: 4   # capped at the cores this machine has
    eval_stride: 5
