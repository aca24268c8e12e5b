# Soft agent: CIL on soft-masked frames, lam * I + (1 - lam) * I * F.
# Paper size: CIL width 1, batch 120, Adam lr 2e-4, test-set validation every 10,000 steps.
# gazeattn fit --config <this> --seed_everything 1   (the paper averages three seeds); then
# gazeattn test --config <this> --ckpt_path <log dir>/checkpoints/last.ckpt  -> table2_row.csv in the log dir
seed_everything: 1
trainer:
  max_steps: 200000
  val_check_interval: 10000
  check_val_every_n_epoch: null
  num_sanity_val_steps: 0
  log_every_n_steps: 100
  logger:
    class_path: lightning.pytorch.loggers.TensorBoardLogger
    init_args:
      save_dir: lightning_logs
      name: agents/soft
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        every_n_train_steps: 10000
        save_last: true
        save_top_k: 1
model:
  class_path: gazeattn.tasks.agent.AgentTask
  init_args:
    agent: soft
    lr: 2.0e-4
    model:
      class_path: gazeattn.models.cil.CIL
      init_args:
        width: 1.0
data:
  class_path: gazeattn.data.driving_datamodule.DrivingDataModule
  init_args:
    root: data/corl2017
    input: soft
    lam: 0.5
    batch_size: 120
    num_workers: 4
    speed_factor: 25.0
    augment: false
    convert_on: auto   # frames to float and masked on the GPU after the transfer (uint8 crosses), in the workers on a CPU
