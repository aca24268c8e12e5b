# Demo: the fusion fine-tunes 200 steps at lr 1e-3 from the branch runs (after configs/demo/dreyeve.yaml).
trainer:
  max_steps: 200
model:
  init_args:
    lr: 1.0e-3
    model:
      init_args:
        checkpoints:
          rgb: lightning_logs/demo/gaze/rgb_branch
          flow: lightning_logs/demo/gaze/flow_branch
