# make study-methods = make study, then gazeattn demo --config configs/study/methods.yaml
# Every published way of using gaze in an imitation agent beside the paper's (docs/gaze-methods.md): gmd
# (gaze-modulated dropout), agil (averaged raw and masked stacks), visarl (the map as a 4th channel): gaze at
# test; cgl (coverage loss), gabril (activation-map regression), gril (gaze-location head): gaze in training only.
# At the study's largest size (240 files, 48,000 frames: where its closed loop drives), 5 seeds each, the study's
# 400 steps and its other choices (configs/study/agents.yaml), so that raw, hard, dual and dual_raw are the
# study's own runs of that size (skipped as complete); every agent of the size driven on the study's closed loop
# into a folder of its own, then the study's report at that size: reports/study_methods/report.md.
# The study's roots (its logs, data, gaze models and attention maps: run `make study` first).
logs: lightning_logs/study
report: reports/study_methods
data: data/study
threads: 1   # one intra-op thread a run, two runs side by side on 2 cores
times: times_methods.md   # lightning_logs/study/pipeline/: the study's own times.md stays
stages:
  - name: agents_methods
    fit: [configs/trainer/agent.yaml, configs/data/driving.yaml, "configs/agents/{agent}.yaml",
          configs/study/agents.yaml]
    run_name: agents/files{train_files}/{agent}/seed{seed}
    args: [--seed_everything, "{seed}", --data.init_args.root, "{data}/corl2017",
           --data.init_args.train_files, "{train_files}"]
    foreach: {train_files: [240], agent: [cgl, gabril, gril, gmd, agil, visarl], seed: [1, 2, 3, 4, 5]}
  - name: drive_methods
    after: [agents_methods]
    run: >-
      drive --config configs/study/drive.yaml --config configs/study/drive_methods.yaml
      --agents '[expert, blind, "{logs}/agents/files{train_files}/*/seed*"]'
      --gaze {logs}/gaze/intention --corl2017 {data}/corl2017 --out {logs}/drive_methods
    foreach: {train_files: [240]}
  - name: report_methods
    after: [drive_methods]
    run: >-
      study-report --config configs/study/report.yaml --config configs/study/report_methods.yaml
      --logs {logs} --out {report} --cil_root {data}/corl2017
