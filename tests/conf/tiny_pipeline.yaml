# A tiny pipeline of the demo's configs for tests/test_parallel_pipeline.py: two gaze fits and two agent fits
# that can run side by side, then the tables. No loader worker processes: starting them is much of a few-step
# run. Paths relative to the folder it runs in ({{ }}: a literal brace).
logs: lightning_logs/tiny
report: reports/tiny
data: data/tiny
threads: 1
stages:
  - name: synth
    run: >-
      synth --config configs/demo/synth.yaml --out {data} --workers 1 --recordings.frames 24
      --recordings.sets '[{{prefix: Town01_s01, town: Town01, subject: s01, episodes: 2}},
      {{prefix: Town01_val_s01, town: Town01, subject: s01, episodes: 1}},
      {{prefix: Town01_test_s02, town: Town01, subject: s02, episodes: 1}}]'
      --cil.frames_per_file 16 --cil.chunk_files 1 --cil.train '[{{town: Town01, files: 2}}, {{town: Town01, files: 1}}]'
      --cil.val '[{{town: Town01, files: 1}}, {{town: Town02, files: 1}}]'
    done: ["{data}/recordings", "{data}/corl2017/SeqTrain", "{data}/corl2017/SeqVal"]
  - name: prepare
    after: [synth]
    run: prepare --config configs/demo/prepare.yaml --root {data} --cache {data}/gaze_cache --workers 1
    done: ["{data}/gaze_cache/index.json"]
  - name: gaze
    after: [prepare]
    fit: [configs/trainer/gaze.yaml, configs/data/gaze.yaml, "configs/gaze/{model}.yaml", configs/demo/gaze.yaml,
          "configs/demo/{size}.yaml"]
    run_name: gaze/{model}
    args: [--data.init_args.cache, "{data}/gaze_cache", --trainer.max_steps, "4", --trainer.val_check_interval, "2",
           --trainer.enable_progress_bar, "false", --data.init_args.batch_size, "2",
           --data.init_args.num_workers, "0"]
    foreach: {model: [rgb_branch, mean_map], size: [dreyeve, mean_map]}
    zip: true
  - name: agents
    after: [synth]
    fit: [configs/trainer/agent.yaml, configs/data/driving.yaml, configs/agents/raw.yaml, configs/demo/agents.yaml]
    run_name: agents/raw/seed{seed}
    args: [--seed_everything, "{seed}", --data.init_args.root, "{data}/corl2017", --trainer.max_steps, "4",
           --trainer.val_check_interval, "2", --trainer.enable_progress_bar, "false", --data.init_args.batch_size, "8",
           --data.init_args.num_workers, "0", --data.init_args.val_files, "1"]
    foreach: {seed: [1, 2]}
  - name: table1
    after: [gaze]
    run: table1 --runs '[{logs}/gaze/rgb_branch, {logs}/gaze/mean_map]' --out {report}/table1.md
  - name: table2
    after: [agents]
    run: table2 --runs '[{logs}/agents]' --out {report}/table2.md --cil_root {data}/corl2017
