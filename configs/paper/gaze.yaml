# Paper size, every gaze fit: the paper's values are the base configs' own; this overlay says where the data
# and the runs are (data/paper, lightning_logs/paper: configs/paper/pipeline.yaml's roots).
trainer:
  logger:
    init_args:
      name: paper
data:
  init_args:
    cache: data/paper/gaze_cache
