# GRIL agent: CIL trained with L_BC + gaze_weight * MSE of a head predicting the map's centre of mass (Thakur et al. 2021).
# Train-only gaze: it drives on the raw frame, with no gaze model. Spec and uncertainties: docs/gaze-methods.md.
# Paper values (configs/trainer/agent.yaml, configs/data/driving.yaml): CIL width 1, batch 120, Adam 2e-4.
# gazeattn fit --config configs/trainer/agent.yaml --config configs/data/driving.yaml --config configs/agents/gril.yaml --config configs/paper/agents.yaml --seed_everything 1
trainer:
  logger:
    init_args:
      version: agents/gril/seed{seed}   # the seed's folder: seed_everything's (--seed_everything 2: agents/gril/seed2)
model:
  class_path: AgentTask
  init_args:
    agent: gril
    lr: 2.0e-4
    model:
      class_path: gazeattn.models.gaze_agents.GRILCIL
      init_args:
        width: 1.0
        gaze_weight: 10.0
data:
  init_args:
    input: gaze
