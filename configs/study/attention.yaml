# gazeattn predict --config configs/predict/attention.yaml --config configs/demo/attention.yaml
#   --config configs/study/attention.yaml: the demo's attention maps (the intention-branched model at demo
# size) for every frame of the study's CoRL2017 files, from the study's gaze run.
model:
  init_args:
    checkpoint: lightning_logs/study/gaze/intention
data:
  init_args:
    root: data/study/corl2017
    cache: data/study/gaze_cache
