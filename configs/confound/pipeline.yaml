# gazeattn demo --config configs/confound/pipeline.yaml (docs/confound.md: the positive control's first step)
# The confounded world's cue strength is tuned on the raw agent alone: each arm's world (clean: no cue; previous:
# the previous action drawn in the bottom-left patch; random: an uninformative random cue there), the raw agent
# trained on it as the demo trains its agents (configs/demo/agents.yaml: 400 steps, validation on SeqTrain's last
# 6 files) with 5 seeds, driven in the same arm's world (the patch then shows the agent's own last action), and
# Table III per arm. The control holds when raw's success in the confounded arm is at least 20 points below the
# clean arm's (by interval) while the random arm stays within 10 points of it; else raise confound.strength in
# configs/confound/synth_previous.yaml (the patch's opacity, 1 = solid) or the patch, and run again.
logs: lightning_logs/confound
report: reports/confound
data: data/confound
threads: 1   # tiny models: one intra-op thread each, two jobs side by side on 2 cores
stages:
  # 1. each arm's world: the demo's recordings and CoRL2017 files, the cue drawn as the arm says
  - name: synth
    run: synth --config "configs/confound/synth_{arm}.yaml"
    done: ["{data}/{arm}/recordings", "{data}/{arm}/corl2017/SeqTrain", "{data}/{arm}/corl2017/SeqVal"]
    foreach: {arm: [clean, previous, random]}
  # 2. the raw agent of each arm, 5 seeds (the calibrated intervals' fewest for a verdict is 3)
  - name: agents
    after: [synth]
    fit: [configs/trainer/agent.yaml, configs/data/driving.yaml, configs/agents/raw.yaml, configs/demo/agents.yaml,
          "configs/confound/agents_{arm}.yaml"]
    run_name: "{arm}/agents/raw/seed{seed}"
    args: [--seed_everything, "{seed}"]
    foreach: {arm: [clean, previous, random], seed: [1, 2, 3, 4, 5]}
  # 3. each arm's agents in the closed loop of their own world, with the expert and the image-blind agent
  #    (then: gazeattn table3 --episodes '[lightning_logs/confound/<arm>/drive]' --out reports/confound/<arm>.md)
  - name: drive
    after: [agents]
    run: drive --config configs/demo/drive.yaml --config "configs/confound/drive_{arm}.yaml"
    done: ["{logs}/{arm}/drive/episodes.jsonl"]
    foreach: {arm: [clean, previous, random]}
