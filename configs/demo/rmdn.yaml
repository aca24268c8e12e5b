# Demo size of RMDN: 4-frame clips, 32x32 coarse, 64x64 full, width 1/8, a 32-unit LSTM.
model:
  init_args:
    model:
      init_args:
        frames: 4
        coarse_size: 32
        full_size: 64
        width: 0.125
        hidden: 32
