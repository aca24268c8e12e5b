# Attention maps for every CoRL2017 driving frame (stage 4): the trained intention-branched gaze model over
# clips of the CoRL2017 files, written as sidecars <root>/attention/<split>/data_XXXXX.h5 (docs/attention.md).
# Paper values; the model's sizes must be those it was trained with (configs/gaze/intention.yaml, the size
# overlay); the cache gives the flow settings. Resumable: files already written are skipped.
# gazeattn predict --config configs/predict/attention.yaml --config configs/paper/attention.yaml
return_predictions: false
trainer:
  logger: false
  enable_checkpointing: false
  callbacks:
    - class_path: AttentionWriter
      init_args:
        dtype: uint8
model:
  class_path: AttentionPredictor
  init_args:
    checkpoint: lightning_logs/paper/gaze/intention   # a run folder (its best validation checkpoint) or a .ckpt
    model:
      class_path: IntentionBranched
      init_args:
        domains: [rgb, flow]
        frames: 16
        coarse_size: 112
        full_size: 448
        crop_size: 112
        width: 1.0
data:
  class_path: DrivingClipsDataModule
  init_args:
    frames: 16
    splits: [SeqTrain, SeqVal]
    domains: [rgb, flow]
    batch_size: 8
    num_workers: 4   # capped at the cores this machine has
