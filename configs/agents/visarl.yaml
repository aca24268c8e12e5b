# ViSaRL agent (CNN form): CIL with the attention map as a fourth input channel (Liang et al. 2024).
# The attention map is needed at test, from the gaze model in the loop. Spec and uncertainties: docs/gaze-methods.md.
# Paper values (configs/trainer/agent.yaml, configs/data/driving.yaml): CIL width 1, batch 120, Adam 2e-4.
# gazeattn fit --config configs/trainer/agent.yaml --config configs/data/driving.yaml --config configs/agents/visarl.yaml --config configs/paper/agents.yaml --seed_everything 1
trainer:
  logger:
    init_args:
      version: agents/visarl/seed{seed}   # the seed's folder: seed_everything's (--seed_everything 2: agents/visarl/seed2)
model:
  class_path: AgentTask
  init_args:
    agent: visarl
    lr: 2.0e-4
    model:
      class_path: gazeattn.models.gaze_agents.ViSaRLCIL
      init_args:
        width: 1.0
data:
  init_args:
    input: gaze
