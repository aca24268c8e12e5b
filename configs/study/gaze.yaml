# The study's roots for every gaze fit, after the demo's gaze configs (configs/demo/gaze.yaml and the model's
# demo overlay: the same models, sizes and steps as the demo's Table I): the runs land in lightning_logs/study.
trainer:
  logger:
    init_args:
      name: study
data:
  init_args:
    cache: data/study/gaze_cache
