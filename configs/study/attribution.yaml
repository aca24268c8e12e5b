# gazeattn attribution --config configs/study/attribution.yaml: where the agents look (beyond the paper): captum's
# IntegratedGradients of each agent's steer output on evenly spaced test frames, against the gaze model's map of
# the same frame (CC, KLD, intervals over seeds; gazeattn/reports/attribution.py). The report's section reads it.
runs: ["lightning_logs/study/agents/files240/*/seed*"]
out: reports/study/attribution
frames: 32   # test frames per run
steps: 32    # integration steps from the black frame
