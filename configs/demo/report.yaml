# gazeattn report --config configs/demo/report.yaml (the last stage of make demo)
logs: lightning_logs/demo
out: reports/demo
gaze_runs: [gaze/mean_map, gaze/deepgaze, gaze/mlnet, gaze/rmdn, gaze/rgb_branch, gaze/flow_branch,
            gaze/fusion, gaze/intention]
agents: [raw, baseline, hard, soft, dual]
seeds: [1, 2, 3]
agent_run: agents/{agent}/seed{seed}
examples_run: gaze/intention
cil_root: data/demo/corl2017
mask_split: SeqVal
mask_frame: 120
lam: 0.5
drive_run: drive   # Table III from the drive stage's episodes
attribution: attribution   # where the agents look: the attribution stage's folder under out
rows_out: reports/demo/rows   # what the report read (docs/results/README.md): it writes the same tables again from them
