# The raw agent of the random arm (configs/confound/pipeline.yaml), after configs/demo/agents.yaml's choices: trained
# on the arm's world, its runs under lightning_logs/confound/random/agents/.
trainer:
  logger:
    init_args:
      name: confound/random
data:
  init_args:
    root: data/confound/random/corl2017
