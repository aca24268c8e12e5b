# Attention maps for every CoRL2017 driving frame at paper size: Intention-Branched DR(eye)VE (16-frame
# clips, 112/448, full width) over the train and test files -> <root>/attention/<split>/data_XXXXX.h5.
# gazeattn predict --config configs/agents/attention.yaml --model.init_args.checkpoint <gaze run>/checkpoints/last.ckpt
# Several GPUs: add --trainer.devices N --trainer.strategy ddp (each rank writes whole files of its own).
# Resumable: files already written are skipped.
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
        frames: 16
        coarse_size: 112
        full_size: 448
        crop_size: 112
        width: 1.0
data:
  class_path: gazeattn.data.driving_clips.DrivingClipsDataModule
  init_args:
    root: data/corl2017
    cache: data/gaze_cache
    frames: 16
    splits: [SeqTrain, SeqVal]
    domains: [rgb, flow]
    batch_size: 8
    num_workers: 4
