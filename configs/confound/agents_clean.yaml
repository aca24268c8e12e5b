# The raw agent of the clean arm (configs/confound/pipeline.yaml), after configs/demo/agents.yaml's choices: trained
# on the arm's world, its runs under lightning_logs/confound/clean/agents/.
trainer:
  logger:
    init_args:
      name: confound/clean
data:
  init_args:
    root: data/confound/clean/corl2017
