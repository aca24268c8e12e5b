# Demo size (2-core CPU, minutes), every gaze fit: 400 steps, 4-frame clips of a 64x64 cache, batch 8, no
# plateau schedule, a learning rate raised for the short runs; data/demo and lightning_logs/demo
# (configs/demo/pipeline.yaml's roots). The DR(eye)VE models' sizes: configs/demo/dreyeve.yaml.
trainer:
  max_steps: 400
  val_check_interval: 100
  log_every_n_steps: 10
  logger:
    init_args:
      name: demo
model:
  init_args:
    lr: 3.0e-3
    plateau_patience: null
data:
  init_args:
    cache: data/demo/gaze_cache
    clip_length: 4
    crop_size: 32
    batch_size: 8
    num_workers: 2
    eval_stride: 2
