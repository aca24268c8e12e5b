# MLNet baseline (Table I), trained from scratch (no pretrained VGG weights here) with the KL loss:
# objective: mlnet (MLNet's own loss) collapses to an all-zero map from scratch (see gazeattn/models/mlnet.py).
trainer:
  logger:
    init_args:
      version: gaze/mlnet
model:
  class_path: SaliencyTask
  init_args:
    name: MLNet
    lr: 1.0e-4
    plateau_patience: 5
    model:
      class_path: MLNet
      init_args:
        full_size: 448
        width: 1.0
