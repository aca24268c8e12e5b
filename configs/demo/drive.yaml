# gazeattn drive --config configs/demo/drive.yaml (closed loop, docs/driving.md): the demo pipeline's drive
# stage; its report writes Table III (or: gazeattn table3 --episodes [lightning_logs/demo/drive])
# The demo's every trained agent (5 inputs x 3 seeds), the expert and the image-blind agent, driven in the
# world they learnt from (the synth config's town seed, camera and mount). Sized for ~2 min on 2 cores with 2
# workers: 1 episode per cell of the two short tasks (straight 60-200 m, one_turn 60-250 m) in CoRL2017's four
# conditions (training town and weathers, new weathers, new town, both new), 8 episodes per agent, 136 in all;
# CoRL2017 has 4 tasks x 4 conditions x 25 (configs/paper/drive.yaml). Each agent's first episode goes to
# videos/ as MP4.
agents: [expert, blind, "lightning_logs/demo/agents/*/seed*"]
gaze: lightning_logs/demo/gaze/intention     # its model gives hard, soft and dual their maps, online
corl2017: data/demo/corl2017                 # the blind agent's per-command means (SeqTrain)
synth: configs/demo/synth.yaml
tasks: [straight, one_turn]
conditions: [training, new_weather, new_town, new_town_weather]
episodes: 1
out: lightning_logs/demo/drive
workers: 2
batch: 8     # episodes of an agent side by side, its nets run once per step on all of them (identical lines)
videos: true
