# DeepGaze II-style baseline (Table I): VGG-19 features trained from scratch (the paper uses the pretrained
# model, which cannot be fetched here), readout 16-32-2-1, blur, centre bias from the mean map, softmax.
# Demo size (CPU, minutes): 4-frame clips, 64x64 full / 32x32 coarse and crop, width 1/8, 400 steps.
# gazeattn fit --config configs/demo/gaze_deepgaze.yaml; then
# gazeattn test --config configs/demo/gaze_deepgaze.yaml --ckpt_path <log dir>/checkpoints/last.ckpt -> table1_row.csv there
seed_everything: 1
trainer:
  max_steps: 400
  val_check_interval: 100
  check_val_every_n_epoch: null
  num_sanity_val_steps: 0
  log_every_n_steps: 10
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: lightning_logs
      name: demo_gaze/deepgaze
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
        monitor: val/kld   # the pipeline tests (and builds on) the best validation checkpoint
        mode: min
    - class_path: gazeattn.callbacks.saliency_images.SaliencyImages
      init_args:
        num_images: 4
model:
  class_path: gazeattn.tasks.saliency.SaliencyTask
  init_args:
    name: DeepGaze II
    lr: 3.0e-3
    model:
      class_path: gazeattn.models.deepgaze.DeepGaze
      init_args:
        full_size: 64
        width: 0.125
data:
  class_path: gazeattn.data.gaze_datamodule.GazeDataModule
  init_args:
    cache: data/demo/gaze_cache
    domains: rgb
    clip_length: 4
    crop_size: 32
    batch_size: 8
    num_workers: 2
    eval_stride: 2
