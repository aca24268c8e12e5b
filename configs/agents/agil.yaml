# AGIL agent: two conv stacks, on the raw and the hard-masked frame, their features averaged (Zhang et al. 2018).
# The attention map is needed at test, from the gaze model in the loop. Spec and uncertainties: docs/gaze-methods.md.
# Paper values (configs/trainer/agent.yaml, configs/data/driving.yaml): CIL width 1, batch 120, Adam 2e-4.
# gazeattn fit --config configs/trainer/agent.yaml --config configs/data/driving.yaml --config configs/agents/agil.yaml --config configs/paper/agents.yaml --seed_everything 1
trainer:
  logger:
    init_args:
      version: agents/agil/seed{seed}   # the seed's folder: seed_everything's (--seed_everything 2: agents/agil/seed2)
model:
  class_path: AgentTask
  init_args:
    agent: agil
    lr: 2.0e-4
    model:
      class_path: gazeattn.models.gaze_agents.AGILCIL
      init_args:
        width: 1.0
data:
  init_args:
    input: dual
