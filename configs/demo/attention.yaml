# Demo size, the attention maps: the demo gaze model's sizes (configs/demo/dreyeve.yaml) and roots.
model:
  init_args:
    checkpoint: lightning_logs/demo/gaze/intention
    model:
      init_args:
        frames: 4
        coarse_size: 32
        full_size: 64
        crop_size: 32
        width: 0.125
        prior: true
data:
  init_args:
    root: data/demo/corl2017
    cache: data/demo/gaze_cache
    frames: 4
    batch_size: 16
    num_workers: 2
