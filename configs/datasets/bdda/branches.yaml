# The fused DR(eye)VE and the intention-branched model on BDD-A (Xia et al.) start from this data set's branch
# runs.
model:
  init_args:
    model:
      init_args:
        checkpoints:
          rgb: lightning_logs/bdda/gaze/rgb_branch
          flow: lightning_logs/bdda/gaze/flow_branch
