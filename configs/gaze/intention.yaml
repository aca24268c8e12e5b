# Intention-Branched DR(eye)VE (the paper's model, Table I): one RGB + flow model per command (follow,
# left, right, straight; 'none' uses follow), each starting from the branch runs (paper values).
trainer:
  logger:
    init_args:
      version: gaze/intention
model:
  class_path: SaliencyTask
  init_args:
    name: Intention-Branched DR(eye)VE
    lr: 1.0e-4
    plateau_patience: 5
    model:
      class_path: IntentionBranched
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
