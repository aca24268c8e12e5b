# The fused DR(eye)VE and the intention-branched model on DR(eye)VE (Palazzi et al.) start from this data set's
# branch runs.
model:
  init_args:
    model:
      init_args:
        checkpoints:
          rgb: lightning_logs/dreyeve/gaze/rgb_branch
          flow: lightning_logs/dreyeve/gaze/flow_branch
