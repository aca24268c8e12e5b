# The trainer of every gaze fit (paper values; configs/demo/gaze.yaml changes the steps for the demo).
# A run lands in lightning_logs/<name>/<version>: name from the size overlay (demo, paper), version the run's
# name from the model config (gaze/rgb_branch, ...), so a rerun continues its own folder (--ckpt_path last).
seed_everything: 1
trainer:
  max_steps: 100000
  val_check_interval: 2000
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
        save_last: true
        monitor: val/kld   # the pipeline tests (and builds on) the best validation checkpoint
        mode: min
    - class_path: SaliencyImages
      init_args:
        num_images: 4
    - class_path: SaliencyTestExamples   # a few test frames with their maps (the report's Figure 5)
      init_args:
        num_examples: 4
