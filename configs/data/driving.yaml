# The driving data of every agent fit: CoRL2017 frames, raw or masked (paper values: batch 120, speed / 25).
# The agent config picks the input; the size overlay gives the data root.
data:
  class_path: DrivingDataModule
  init_args:
    input: raw
    lam: 0.5
    batch_size: 120
    num_workers: 4   # capped at the cores this machine has
    speed_factor: 25.0
    augment: false
    convert_on: auto   # frames to float and masked on the GPU after the transfer (uint8 crosses), in the workers on a CPU
