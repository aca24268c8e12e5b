# MLNet baseline (Table I), trained from scratch (no pretrained VGG weights here) with the KL loss:
# objective: mlnet (MLNet's own loss) collapses to an all-zero map from scratch (see gazeattn/models/mlnet.py).
# Paper size: 16-frame clips, 448x448 full / 112x112 coarse and crop, full widths, batch 16, Adam 1e-4,
# ReduceLROnPlateau(0.5, patience 5, min 1e-6) on val/kld (DR(eye)VE's schedule).
# gazeattn fit --config configs/gaze/mlnet.yaml; then
# gazeattn test --config configs/gaze/mlnet.yaml --ckpt_path <log dir>/checkpoints/last.ckpt -> table1_row.csv there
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
      name: gaze/mlnet
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
    - class_path: gazeattn.callbacks.saliency_images.SaliencyImages
      init_args:
        num_images: 4
model:
  class_path: gazeattn.tasks.saliency.SaliencyTask
  init_args:
    name: MLNet
    lr: 1.0e-4
    plateau_patience: 5
    model:
      class_path: gazeattn.models.mlnet.MLNet
      init_args:
        full_size: 448
        width: 1.0
data:
  class_path: gazeattn.data.gaze_datamodule.GazeDataModule
  init_args:
    cache: data/paper/gaze_cache
    domains: rgb
    clip_length: 16
    crop_size: 112
    batch_size: 16
    num_workers: 4
    eval_stride: 5
