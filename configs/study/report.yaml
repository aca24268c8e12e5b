# gazeattn study-report --config configs/study/report.yaml (the last stage of configs/study/pipeline.yaml):
# every agent against raw at every training-set size, the verdicts per size and over every size, the learning
# speed and Table II per size, Table III at the largest size, Table I -> reports/study/report.md.
logs: lightning_logs/study
out: reports/study
gaze_runs: [gaze/mean_map, gaze/deepgaze, gaze/mlnet, gaze/rmdn, gaze/rgb_branch, gaze/flow_branch,
            gaze/fusion, gaze/intention]
agents: [raw, baseline, hard, soft, dual, dual_raw]
seeds: [1, 2, 3, 4, 5]
sizes: [15, 60, 240]   # train_files of the agents stage's foreach (SeqTrain's first N files), smallest first
agent_run: agents/files{train_files}/{agent}/seed{seed}
cil_root: data/study/corl2017
drive_run: drive   # Table III from the drive stage's episodes (the largest size's agents)
attribution: attribution   # where the agents look: the attribution stage's folder under out
rows_out: reports/study/rows   # what the report read (docs/results/README.md): it writes the same tables again from them
