# Paper size, every agent fit: where the driving data and the runs are (configs/paper/pipeline.yaml's roots).
trainer:
  logger:
    init_args:
      name: paper
data:
  init_args:
    root: data/paper/corl2017
