# GMD agent: CIL with gaze-modulated dropout after conv block 4 (keep probability 0.7 g + 0.3; Chen et al. 2019).
# The attention map is needed at test (the expected mask), from the gaze model in the loop. Spec and uncertainties: docs/gaze-methods.md.
# Paper values (configs/trainer/agent.yaml, configs/data/driving.yaml): CIL width 1, batch 120, Adam 2e-4.
# gazeattn fit --config configs/trainer/agent.yaml --config configs/data/driving.yaml --config configs/agents/gmd.yaml --config configs/paper/agents.yaml --seed_everything 1
trainer:
  logger:
    init_args:
      version: agents/gmd/seed{seed}   # the seed's folder: seed_everything's (--seed_everything 2: agents/gmd/seed2)
model:
  class_path: AgentTask
  init_args:
    agent: gmd
    lr: 2.0e-4
    model:
      class_path: gazeattn.models.gaze_agents.GMDCIL
      init_args:
        width: 1.0
        p: 0.7
        blocks: [4]   # IGMD, the original placement: [1, 2]
data:
  init_args:
    input: gaze
