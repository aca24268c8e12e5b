# gazeattn demo --config configs/datasets/dreyevr/pipeline.yaml
# DR(eye)VE and the intention-branched model trained on DReyeVR recordings (VR eye tracking in CARLA) at the
# paper's sizes, then Table I on
# its test split. For users with the data and a GPU: put the data set in data/dreyevr as it ships
# (<root>/<recording>/recorder.txt (show_recorder_file_info.py -a) and the frames of one synchronised replay).
# Commands: left/right/follow derived from the ego vehicle's transforms in the dump.
# Each stage is skipped when its outputs are complete; add e.g. `--trainer.devices 4 --trainer.strategy ddp`
# to a stage's args (or `overrides`) for several GPUs.
logs: lightning_logs/dreyevr
report: reports/dreyevr
data: data/dreyevr
resources: {timeout_min: 2880, nodes: 1, tasks_per_node: 1, gpus_per_node: 1, cpus_per_task: 8, mem_gb: 64}
stages:
  - name: prepare
    run: prepare --config configs/datasets/dreyevr/prepare.yaml --root {data} --cache {data}/gaze_cache
    resources: {gpus_per_node: 0, cpus_per_task: 16, mem_gb: 32}
    done: ["{data}/gaze_cache/index.json", "{data}/gaze_cache/mean_map.h5"]
  - name: gaze_branches
    after: [prepare]
    fit: [configs/trainer/gaze.yaml, configs/data/gaze.yaml, "configs/gaze/{branch}_branch.yaml",
          configs/datasets/dreyevr/gaze.yaml]
    run_name: gaze/{branch}_branch
    args: [--data.init_args.cache, "{data}/gaze_cache"]
    foreach: {branch: [rgb, flow]}
  - name: gaze_fusion
    after: [gaze_branches]
    fit: [configs/trainer/gaze.yaml, configs/data/gaze.yaml, configs/gaze/fusion.yaml,
          configs/datasets/dreyevr/gaze.yaml, configs/datasets/dreyevr/branches.yaml]
    run_name: gaze/fusion
    args: [--data.init_args.cache, "{data}/gaze_cache",
           --model.init_args.model.init_args.checkpoints.rgb, "{logs}/gaze/rgb_branch",
           --model.init_args.model.init_args.checkpoints.flow, "{logs}/gaze/flow_branch"]
  - name: gaze_intention
    after: [gaze_branches]
    fit: [configs/trainer/gaze.yaml, configs/data/gaze.yaml, configs/gaze/intention.yaml,
          configs/datasets/dreyevr/gaze.yaml, configs/datasets/dreyevr/branches.yaml]
    run_name: gaze/intention
    args: [--data.init_args.cache, "{data}/gaze_cache",
           --model.init_args.model.init_args.checkpoints.rgb, "{logs}/gaze/rgb_branch",
           --model.init_args.model.init_args.checkpoints.flow, "{logs}/gaze/flow_branch"]
  - name: table1
    after: [gaze_fusion, gaze_intention]
    resources: {gpus_per_node: 0, cpus_per_task: 2, mem_gb: 8, timeout_min: 60}
    run: >-
      table1 --config configs/datasets/dreyevr/table1.yaml
      --runs "[{logs}/gaze/fusion, {logs}/gaze/intention]" --out {report}/table1.md
