# Demo size of the DR(eye)VE models (branches, fusion, intention-branched; after configs/demo/gaze.yaml):
# 4-frame clips, 64x64 full / 32x32 coarse and crop, width 1/8, and the mean map G as a centre bias
# (`prior`, from scratch on 2,400 frames; see SaliencyBranch).
model:
  init_args:
    model:
      init_args:
        frames: 4
        coarse_size: 32
        full_size: 64
        crop_size: 32
        width: 0.125
        prior: true
