# The fused DR(eye)VE and the intention-branched model on DADA-2000 (Fang et al.) start from this data set's branch
# runs.
model:
  init_args:
    model:
      init_args:
        checkpoints:
          rgb: lightning_logs/dada/gaze/rgb_branch
          flow: lightning_logs/dada/gaze/flow_branch
