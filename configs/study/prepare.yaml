# gazeattn prepare --config configs/demo/prepare.yaml --config configs/study/prepare.yaml: the demo's gaze cache
# (sizes, Farneback flow, fixation maps, splits) under the study's data root.
root: data/study
cache: data/study/gaze_cache
