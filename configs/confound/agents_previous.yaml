# The raw agent of the previous arm (configs/confound/pipeline.yaml), after configs/demo/agents.yaml's choices: trained
# on the arm's world, its runs under lightning_logs/confound/previous/agents/.
trainer:
  logger:
    init_args:
      name: confound/previous
data:
  init_args:
    root: data/confound/previous/corl2017
