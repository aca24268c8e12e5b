# gazeattn drive --config configs/demo/drive.yaml --config configs/confound/drive_random.yaml   (docs/confound.md)
# The demo's closed loop in the random arm's world: `synth` names the arm's synth config, whose `confound` block
# the environment draws on every frame (the agent's own previous action in the confounded arm), so each arm's
# agents drive the world their data came from. agents / gaze: where the arm's runs are expected (trained on
# data/confound/random as the demo's on data/demo); give others with --agents / --gaze.
synth: configs/confound/synth_random.yaml
corl2017: data/confound/random/corl2017
agents: [expert, blind, "lightning_logs/confound/random/agents/*/seed*"]
gaze: lightning_logs/confound/random/gaze/intention
out: lightning_logs/confound/random/drive
