# DR(eye)VE (Table I): the RGB and flow branches fine-tuned together from their checkpoints, fused
# with learned non-negative weights.
# Demo size (CPU, minutes): 4-frame clips, 64x64 full / 32x32 coarse and crop, width 1/8, 200 steps.
# gazeattn fit --config configs/demo/gaze_fusion.yaml; then
# gazeattn test --config configs/demo/gaze_fusion.yaml --ckpt_path <log dir>/checkpoints/last.ckpt -> table1_row.csv there
# The branch checkpoints: override with --model.init_args.model.init_args.checkpoints.rgb PATH (and .flow).
seed_everything: 1
trainer:
  max_steps: 200
  val_check_interval: 100
  check_val_every_n_epoch: null
  num_sanity_val_steps: 0
  log_every_n_steps: 10
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: lightning_logs
      name: demo_gaze/fusion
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
    name: DR(eye)VE
    lr: 1.0e-3
    model:
      class_path: gazeattn.models.dreyeve.MultiBranch
      init_args:
        domains: [rgb, flow]
        checkpoints:
          rgb: lightning_logs/demo_gaze/rgb_branch/version_0/checkpoints/last.ckpt
          flow: lightning_logs/demo_gaze/flow_branch/version_0/checkpoints/last.ckpt
        frames: 4
        coarse_size: 32
        full_size: 64
        crop_size: 32
        width: 0.125
        prior: true   # demo: the mean map G as a centre bias (from scratch on 2,400 frames; see SaliencyBranch)
data:
  class_path: gazeattn.data.gaze_datamodule.GazeDataModule
  init_args:
    cache: data/demo/gaze_cache
    domains: both
    clip_length: 4
    crop_size: 32
    batch_size: 8
    num_workers: 2
    eval_stride: 2
