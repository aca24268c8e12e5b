# RMDN baseline (Table I): C3D features, LSTM, mixture of 20 Gaussians; NLL of the ground-truth map.
# Paper size: 16-frame clips, 448x448 full / 112x112 coarse and crop, full widths, batch 16, Adam 1e-4,
trainer:
  logger:
    init_args:
      version: gaze/rmdn
model:
  class_path: SaliencyTask
  init_args:
    name: RMDN
    lr: 1.0e-4
    plateau_patience: 5
    model:
      class_path: RMDN
      init_args:
        frames: 16
        coarse_size: 112
        full_size: 448
        width: 1.0
