# Paper size, the attention maps: where the driving data, the gaze cache and the gaze run are.
model:
  init_args:
    checkpoint: lightning_logs/paper/gaze/intention
data:
  init_args:
    root: data/paper/corl2017
    cache: data/paper/gaze_cache
