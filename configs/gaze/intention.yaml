# Intention-Branched DR(eye)VE (the paper's model, Table I): one RGB + flow model per command (follow,
# left, right, straight; 'none' uses follow), each starting from the plain branch checkpoints.
# Paper size: 16-frame clips, 448x448 full / 112x112 coarse and crop, full widths, batch 16, Adam 1e-4,
# ReduceLROnPlateau(0.5, patience 5, min 1e-6) on val/kld (DR(eye)VE's schedule).
# gazeattn fit --config configs/gaze/intention.yaml; then
# gazeattn test --config configs/gaze/intention.yaml --ckpt_path <log dir>/checkpoints/last.ckpt -> table1_row.csv there
# The branch checkpoints: override with --model.init_args.model.init_args.checkpoints.rgb PATH (and .flow).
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
      name: gaze/intention
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
    - class_path: gazeattn.callbacks.saliency_images.SaliencyImages
      init_args:
        num_images: 4
    - class_path: gazeattn.callbacks.test_examples.SaliencyTestExamples   # Figure 5 of the report
      init_args:
        num_examples: 4
model:
  class_path: gazeattn.tasks.saliency.SaliencyTask
  init_args:
    name: Intention-Branched DR(eye)VE
    lr: 1.0e-4
    plateau_patience: 5
    model:
      class_path: gazeattn.models.dreyeve.IntentionBranched
      init_args:
        domains: [rgb, flow]
        checkpoints:
          rgb: lightning_logs/gaze/rgb_branch/version_0/checkpoints/last.ckpt
          flow: lightning_logs/gaze/flow_branch/version_0/checkpoints/last.ckpt
        frames: 16
        coarse_size: 112
        full_size: 448
        crop_size: 112
        width: 1.0
data:
  class_path: gazeattn.data.gaze_datamodule.GazeDataModule
  init_args:
    cache: data/paper/gaze_cache
    domains: both
    clip_length: 16
    crop_size: 112
    batch_size: 16
    num_workers: 4
    eval_stride: 5
