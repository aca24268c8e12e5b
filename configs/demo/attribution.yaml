# gazeattn attribution --config configs/demo/attribution.yaml: where the agents look (beyond the paper): captum's
# IntegratedGradients of each agent's steer output on evenly spaced test frames, against the gaze model's map of
# the same frame (CC, KLD, intervals over seeds; gazeattn/reports/attribution.py). The report's section reads it.
runs: ["lightning_logs/demo/agents/*/seed*"]
out: reports/demo/attribution
frames: 32   # test frames per run
steps: 32    # integration steps from the black frame
