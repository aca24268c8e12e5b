# Demo: the intention-branched model fine-tunes 300 steps at lr 1e-3 from the branch runs (after dreyeve.yaml).
trainer:
  max_steps: 300
model:
  init_args:
    lr: 1.0e-3
    model:
      init_args:
        checkpoints:
          rgb: lightning_logs/demo/gaze/rgb_branch
          flow: lightning_logs/demo/gaze/flow_branch
