# Attention maps for every demo driving frame (stage 4): the trained intention-branched gaze model over
# clips of the CoRL2017 files, written as sidecars <root>/attention/<split>/data_XXXXX.h5 (docs/attention.md).
# gazeattn predict --config configs/demo/attention.yaml --model.init_args.checkpoint <gaze run>/checkpoints/last.ckpt
# The model's sizes must be those it was trained with (configs/demo gaze configs; the cache gives full/coarse
# sizes and the flow settings). Resumable: files already written are skipped.
return_predictions: false
trainer:
  logger: false
  enable_checkpointing: false
  callbacks:
    - class_path: gazeattn.callbacks.attention_writer.AttentionWriter
      init_args:
        dtype: uint8
model:
  class_path: gazeattn.tasks.predict_attention.AttentionPredictor
  init_args:
    checkpoint: lightning_logs/gaze/intention/version_0/checkpoints/last.ckpt
    model:
      class_path: gazeattn.models.dreyeve.IntentionBranched
      init_args:
        domains: [rgb, flow]
        frames: 4
        coarse_size: 32
        full_size: 64
        crop_size: 32
        width: 0.125
        prior: true   # as the gaze model was trained (configs/demo/gaze_intention.yaml)
data:
  class_path: gazeattn.data.driving_clips.DrivingClipsDataModule
  init_args:
    root: data/demo/corl2017
    cache: data/demo/gaze_cache
    frames: 4
    splits: [SeqTrain, SeqVal]
    domains: [rgb, flow]
    batch_size: 16
    num_workers: 2
