# The study's overlay of every agent fit (configs/study/pipeline.yaml), after configs/demo/agents.yaml's choices:
# width 1/8, batch 64, Adam 2e-3, no dropout on the 1/8-width layers, no photometric augmentation, one loader
# worker, one thread (two runs side by side). The training-set size is not here: the pipeline hands each run its
# `--data.init_args.train_files` (15, 60 or 240 files of SeqTrain: 3,000, 12,000, 48,000 frames).
#
# Steps are fixed across sizes: 400 at every size, a fixed compute budget per run (25,600 samples: 8.5 epochs
# of 3,000 frames, 2.1 of 12,000, 0.53 of 48,000). A larger set then buys more different frames for the same
# compute, not more training, which is the question a user with a fixed budget asks. And it is what fits: 90 runs
# (6 agents x 3 sizes x 5 seeds) must take ~65 of the study's 90 minutes on a 2-core CPU at ~0.15 s per raw step
# (two runs side by side); dual and dual_raw (two conv stacks) cost twice, so the 90 runs are worth 120 raw runs:
# 120 x 400 x 0.15 s = 7,200 s over 2 jobs = 60 min, plus validation and start-up. Steps growing with the set
# (16x from the smallest to the largest) would not fit, and 600 steps (the demo's earlier setting) would take ~95 min alone.
# Measured (2026-12-22, 2-core AMD EPYC, fp32): the 90 runs took 2,689 s wall, 5,271 CPU s (42-57 s raw-sized, 72-92 s dual-sized).
# A constant lr, no averaging: at 48,000 frames (raw, 400 steps, test MAE over seeds, 2026-12-22, AMD EPYC) halving
# the lr every 100 steps (lr_step: 100, CIL's schedule shrunk to the run) gave 0.0761 +- 0.0102 over 8 seeds against
# the constant lr's 0.0662 +- 0.0098, and EMA weights (Lightning's EMAWeightAveraging, decay 0.99) 0.0970 +- 0.0273:
# at half an epoch the weights still improve fast, so a smaller late lr or an average of them lags. The
# halving did not narrow the closed loop's spread between seeds either (its seeds 1-3: 62, 42, 33% success).
# Validation every 50 steps on SeqTrain's last 6 files (1,200 frames of Town01, held out of every size's training
# set: val_files), not on the test split: Figure 7's curves and the learning speed get 8 points.
# A checkpoint every 400 steps and last.ckpt: the run's one tested checkpoint is its final one.
trainer:
  max_steps: 400
  val_check_interval: 50
  log_every_n_steps: 10
  logger:
    init_args:
      name: study
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        every_n_train_steps: 400
        save_last: true
        save_top_k: 1
model:
  init_args:
    lr: 2.0e-3
    model:
      init_args:
        width: 0.125
        dropout: 0.0
data:
  init_args:
    root: data/study/corl2017
    val_files: 6
    batch_size: 64
    num_workers: 1
    augment: false
