# The trainer of every agent fit (paper values: test-set validation every 10,000 steps; configs/demo/agents.yaml
# changes the steps for the demo). A run lands in lightning_logs/<name>/<version> (see configs/trainer/gaze.yaml).
seed_everything: 1
trainer:
  max_steps: 200000
  val_check_interval: 10000
  check_val_every_n_epoch: null
  num_sanity_val_steps: 0
  log_every_n_steps: 100
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: lightning_logs
      name: paper
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        every_n_train_steps: 10000
        save_last: true
        save_top_k: 1
