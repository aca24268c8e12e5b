# The fused and intention-branched gaze models start from the study's own branch runs (after
# configs/demo/fusion.yaml or configs/demo/intention.yaml, which name the demo's).
model:
  init_args:
    model:
      init_args:
        checkpoints:
          rgb: lightning_logs/study/gaze/rgb_branch
          flow: lightning_logs/study/gaze/flow_branch
