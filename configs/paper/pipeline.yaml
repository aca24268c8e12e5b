# gazeattn demo --config configs/paper/pipeline.yaml   (or: make demo DEMO_CONFIG=configs/paper/pipeline.yaml)
# The paper-size pipeline: 16-frame clips, 112/448, full widths, agents at width 1, batch 120, test-set
# evaluation every 10k steps, 3 seeds. Meant for GPUs and the real data: point the stages at it by
# editing the configs they name (see README "Real data"), or drop the synth stage and keep your data in
# data/paper/{recordings,corl2017}. Add e.g. `--trainer.devices 4 --trainer.strategy ddp` to a stage's args
# for several GPUs.
logs: lightning_logs/paper
report: reports/paper
data: data/paper
stages:
  - name: synth
    run: synth --config configs/paper/synth.yaml
    done: ["{data}/recordings", "{data}/corl2017/SeqTrain", "{data}/corl2017/SeqVal"]
  - name: prepare
    run: prepare --config configs/paper/prepare.yaml
    done: ["{data}/gaze_cache/index.json", "{data}/gaze_cache/mean_map.h5"]
  - name: gaze_branches
    fit: configs/gaze/{branch}_branch.yaml
    run_name: gaze/{branch}_branch
    foreach: {branch: [rgb, flow]}
  - name: gaze_fusion
    fit: configs/gaze/fusion.yaml
    run_name: gaze/fusion
    args: [--model.init_args.model.init_args.checkpoints.rgb, "{ckpt:gaze/rgb_branch}",
           --model.init_args.model.init_args.checkpoints.flow, "{ckpt:gaze/flow_branch}"]
  - name: gaze_intention
    fit: configs/gaze/intention.yaml
    run_name: gaze/intention
    args: [--model.init_args.model.init_args.checkpoints.rgb, "{ckpt:gaze/rgb_branch}",
           --model.init_args.model.init_args.checkpoints.flow, "{ckpt:gaze/flow_branch}"]
  - name: gaze_baselines
    fit: configs/gaze/{model}.yaml
    run_name: gaze/{model}
    foreach: {model: [mean_map, mlnet, rmdn, deepgaze]}
  - name: attention
    run: predict --config configs/agents/attention.yaml --model.init_args.checkpoint {ckpt:gaze/intention}
  - name: agents
    fit: configs/agents/{agent}.yaml
    run_name: agents/{agent}/seed{seed}
    args: [--seed_everything, "{seed}"]
    foreach: {agent: [raw, hard, soft, baseline, dual], seed: [1, 2, 3]}
  - name: report
    run: >-
      report --config configs/demo/report.yaml --logs lightning_logs/paper --out reports/paper
      --cil_root data/paper/corl2017
