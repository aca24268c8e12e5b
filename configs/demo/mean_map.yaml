# Demo: the mean map at the demo cache's 64x64 (nothing to train: one step).
trainer:
  max_steps: 1
  val_check_interval: 1
model:
  init_args:
    model:
      init_args:
        full_size: 64
