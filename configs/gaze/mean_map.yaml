# The mean fixation map G of the training set as the prediction for every frame (Table I's floor).
# Nothing to train: one step, then `gazeattn test`.
trainer:
  max_steps: 1
  val_check_interval: 1
  logger:
    init_args:
      version: gaze/mean_map
model:
  class_path: SaliencyTask
  init_args:
    name: Mean fixation map
    lr: 1.0e-4
    model:
      class_path: MeanMap
      init_args:
        full_size: 448
