# tests/conf/kill_pipeline.yaml's agents: a checkpoint every 2 steps, so that a kill mid-fit resumes mid-fit; the
# tiny SeqTrain's last file their validation.
trainer:
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        every_n_train_steps: 2
        save_last: true
        save_top_k: 1
data:
  init_args:
    val_files: 1
