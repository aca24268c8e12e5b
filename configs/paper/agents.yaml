# Paper size, every agent fit: where the driving data (yours, read only), its attention maps and the runs are
# (configs/paper/pipeline.yaml's roots).
trainer:
  logger:
    init_args:
      name: paper
data:
  init_args:
    root: data/corl2017
    # Validation on SeqTrain's last 100 files (20,000 frames, 3% of its 3,289), held out of training, so that
    # no choice is made on SeqVal (the test split, where the paper validated); 0: validate on val_split as it did.
    val_files: 100
    attention_root: cache/paper/attention
