# DR(eye)VE (Table I): the RGB and flow branches fused by learned weights, fine-tuned together from the
# branch runs (paper values). `checkpoints` name the branch runs (folders): their best validation checkpoint.
trainer:
  logger:
    init_args:
      version: gaze/fusion
model:
  class_path: SaliencyTask
  init_args:
    name: DR(eye)VE
    lr: 1.0e-4
    plateau_patience: 5
    model:
      class_path: MultiBranch
      init_args:
        domains: [rgb, flow]
        checkpoints:
          rgb: lightning_logs/paper/gaze/rgb_branch
          flow: lightning_logs/paper/gaze/flow_branch
        frames: 16
        coarse_size: 112
        full_size: 448
        crop_size: 112
        width: 1.0
data:
  init_args:
    domains: both
