# GABRIL agent: CIL trained with L_BC + gaze_weight * MSE(map, own saliency of conv block 5) (Banayeeanzade et al. 2025).
# Train-only gaze: it drives on the raw frame, with no gaze model. Spec and uncertainties: docs/gaze-methods.md.
# Paper values (configs/trainer/agent.yaml, configs/data/driving.yaml): CIL width 1, batch 120, Adam 2e-4.
# gazeattn fit --config configs/trainer/agent.yaml --config configs/data/driving.yaml --config configs/agents/gabril.yaml --config configs/paper/agents.yaml --seed_everything 1
trainer:
  logger:
    init_args:
      version: agents/gabril/seed{seed}   # the seed's folder: seed_everything's (--seed_everything 2: agents/gabril/seed2)
model:
  class_path: AgentTask
  init_args:
    agent: gabril
    lr: 2.0e-4
    model:
      class_path: gazeattn.models.gaze_agents.GABRILCIL
      init_args:
        width: 1.0
        block: 5
        beta: 50.0
        gaze_weight: 10.0
data:
  init_args:
    input: gaze
