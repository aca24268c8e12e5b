# Intention-Branched DR(eye)VE on RGB alone (an ablation beside the paper's model; paper values).
trainer:
  logger:
    init_args:
      version: gaze/intention_rgb_branch
model:
  class_path: SaliencyTask
  init_args:
    name: "Intention-Branched DR(eye)VE, RGB only"
    lr: 1.0e-4
    plateau_patience: 5
    model:
      class_path: IntentionBranched
      init_args:
        domains: [rgb]
        checkpoints:
          rgb: lightning_logs/paper/gaze/rgb_branch
        frames: 16
        coarse_size: 112
        full_size: 448
        crop_size: 112
        width: 1.0
data:
  init_args:
    domains: rgb
