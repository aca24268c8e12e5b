# The fused DR(eye)VE and the intention-branched model on DReyeVR recordings (VR eye tracking in CARLA) start from
# this data set's branch runs.
model:
  init_args:
    model:
      init_args:
        checkpoints:
          rgb: lightning_logs/dreyevr/gaze/rgb_branch
          flow: lightning_logs/dreyevr/gaze/flow_branch
