# Demo size of the single-image baselines, MLNet and DeepGaze II-style: 64x64, width 1/8.
model:
  init_args:
    model:
      init_args:
        full_size: 64
        width: 0.125
