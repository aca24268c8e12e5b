# DeepGaze II-style baseline (Table I): VGG-19 features trained from scratch (the paper uses the pretrained
# model, which cannot be fetched here), readout 16-32-2-1, blur, centre bias from the mean map, softmax.
trainer:
  logger:
    init_args:
      version: gaze/deepgaze
model:
  class_path: SaliencyTask
  init_args:
    name: DeepGaze II
    lr: 1.0e-4
    plateau_patience: 5
    model:
      class_path: DeepGaze
      init_args:
        full_size: 448
        width: 1.0
