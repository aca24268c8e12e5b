# CGL agent: CIL trained with (1 - alpha) L_BC + alpha KL(G || A) on conv block 4 (Saran et al. 2021).
# Train-only gaze: it drives on the raw frame, with no gaze model. Spec and uncertainties: docs/gaze-methods.md.
# Paper values (configs/trainer/agent.yaml, configs/data/driving.yaml): CIL width 1, batch 120, Adam 2e-4.
# gazeattn fit --config configs/trainer/agent.yaml --config configs/data/driving.yaml --config configs/agents/cgl.yaml --config configs/paper/agents.yaml --seed_everything 1
trainer:
  logger:
    init_args:
      version: agents/cgl/seed{seed}   # the seed's folder: seed_everything's (--seed_everything 2: agents/cgl/seed2)
model:
  class_path: AgentTask
  init_args:
    agent: cgl
    lr: 2.0e-4
    model:
      class_path: gazeattn.models.gaze_agents.CGLCIL
      init_args:
        width: 1.0
        block: 4
        alpha: 0.01
data:
  init_args:
    input: gaze
