# The whole demo pipeline in miniature for tests/test_kill_anywhere.py: every stage kind (commands with worker
# pools, fits, tests, attention maps, the closed loop, the report) at the test suite's sizes. Paths relative to
# the folder it runs in ({{ }}: a literal brace).
logs: lightning_logs/kill
report: reports/kill
data: data/kill
threads: 1
stages:
  - name: synth
    run: >-
      synth --config configs/demo/synth.yaml --out {data} --workers 2 --recordings.frames 24
      --recordings.sets '[{{prefix: Town01_s01, town: Town01, subject: s01, episodes: 2}},
      {{prefix: Town01_val_s01, town: Town01, subject: s01, episodes: 1}},
      {{prefix: Town01_test_s02, town: Town01, subject: s02, episodes: 1}}]'
      --cil.frames_per_file 16 --cil.chunk_files 1 --cil.train '[{{town: Town01, files: 2}}, {{town: Town01, files: 1}}]'
      --cil.val '[{{town: Town01, files: 1}}, {{town: Town02, files: 1}}]'
    done: ["{data}/recordings", "{data}/corl2017/SeqTrain", "{data}/corl2017/SeqVal"]
  - name: prepare
    after: [synth]
    run: prepare --config configs/demo/prepare.yaml --root {data} --cache {data}/gaze_cache --workers 2
    done: ["{data}/gaze_cache/index.json", "{data}/gaze_cache/mean_map.h5"]
  - name: gaze_branches
    after: [prepare]
    fit: [configs/trainer/gaze.yaml, configs/data/gaze.yaml, "configs/gaze/{branch}_branch.yaml",
          configs/demo/gaze.yaml, configs/demo/dreyeve.yaml]
    run_name: gaze/{branch}_branch
    args: [--data.init_args.cache, "{data}/gaze_cache", --trainer.max_steps, "6", --trainer.val_check_interval, "2",
           --trainer.enable_progress_bar, "false", --data.init_args.batch_size, "2"]
    foreach: {branch: [rgb, flow]}
  - name: gaze_intention
    after: [gaze_branches]
    fit: [configs/trainer/gaze.yaml, configs/data/gaze.yaml, configs/gaze/intention.yaml,
          configs/demo/gaze.yaml, configs/demo/dreyeve.yaml, configs/demo/intention.yaml]
    run_name: gaze/intention
    args: [--data.init_args.cache, "{data}/gaze_cache", --trainer.max_steps, "6", --trainer.val_check_interval, "2",
           --trainer.enable_progress_bar, "false", --data.init_args.batch_size, "2",
           --model.init_args.model.init_args.checkpoints.rgb, "{logs}/gaze/rgb_branch",
           --model.init_args.model.init_args.checkpoints.flow, "{logs}/gaze/flow_branch"]
  - name: attention
    after: [gaze_intention]
    run: >-
      predict --config configs/predict/attention.yaml --config configs/demo/attention.yaml
      --model.init_args.checkpoint {logs}/gaze/intention --data.init_args.root {data}/corl2017
      --data.init_args.cache {data}/gaze_cache --data.init_args.batch_size 4 --trainer.enable_progress_bar false
  - name: agents
    after: [attention]
    fit: [configs/trainer/agent.yaml, configs/data/driving.yaml, "configs/agents/{agent}.yaml", configs/demo/agents.yaml,
          conf/kill_agents.yaml]
    run_name: agents/{agent}/seed1
    args: [--seed_everything, "1", --data.init_args.root, "{data}/corl2017", --trainer.max_steps, "6",
           --trainer.val_check_interval, "2", --trainer.enable_progress_bar, "false", --data.init_args.batch_size, "8"]
    foreach: {agent: [raw, hard]}
  - name: drive
    after: [agents]
    run: >-
      drive --config configs/demo/drive.yaml --agents '[expert, blind, "{logs}/agents/*/seed*"]'
      --gaze {logs}/gaze/intention --corl2017 {data}/corl2017 --out {logs}/drive --tasks [straight]
      --conditions [training] --workers 2 --max_steps 40
  - name: report
    run: >-
      report --config configs/demo/report.yaml --config conf/kill_report.yaml --logs {logs} --out {report}
      --cil_root {data}/corl2017
