# make demo = gazeattn demo --config configs/demo/pipeline.yaml
# The whole paper on the synthetic world, at demo size (2-core CPU). Each stage is skipped when its outputs
# are complete, so a second run only does what is missing. Runs go to lightning_logs/demo/<run>.
logs: lightning_logs/demo
report: reports/demo
data: data/demo
threads: 1   # tiny models: one intra-op thread each is several times faster on 2 shared cores
stages:
  # 1. the synthetic world: gaze recordings (Town01/Town02) and CoRL2017 expert data
  - name: synth
    run: synth --config configs/demo/synth.yaml
    done: ["{data}/recordings", "{data}/corl2017/SeqTrain", "{data}/corl2017/SeqVal"]
  # 2. the gaze cache: frames, Farneback flow, fixation maps, mean map
  - name: prepare
    run: prepare --config configs/demo/prepare.yaml
    done: ["{data}/gaze_cache/index.json", "{data}/gaze_cache/mean_map.h5"]
  # 3. gaze models (Table I): the branches alone, then fused, then intention-branched; the baselines
  - name: gaze_branches
    fit: configs/demo/gaze_{branch}_branch.yaml
    run_name: gaze/{branch}_branch
    foreach: {branch: [rgb, flow]}
  - name: gaze_fusion
    fit: configs/demo/gaze_fusion.yaml
    run_name: gaze/fusion
    args: [--model.init_args.model.init_args.checkpoints.rgb, "{ckpt:gaze/rgb_branch}",
           --model.init_args.model.init_args.checkpoints.flow, "{ckpt:gaze/flow_branch}"]
  - name: gaze_intention
    fit: configs/demo/gaze_intention.yaml
    run_name: gaze/intention
    args: [--model.init_args.model.init_args.checkpoints.rgb, "{ckpt:gaze/rgb_branch}",
           --model.init_args.model.init_args.checkpoints.flow, "{ckpt:gaze/flow_branch}"]
  - name: gaze_baselines
    fit: configs/demo/gaze_{model}.yaml
    run_name: gaze/{model}
    foreach: {model: [mean_map, mlnet, rmdn, deepgaze]}
  # 4. attention maps for every driving frame, with the intention-branched model (resumable by itself)
  - name: attention
    run: predict --config configs/demo/attention.yaml --model.init_args.checkpoint {ckpt:gaze/intention}
  # 5. the five agents, three seeds each
  - name: agents
    fit: configs/demo/agent_{agent}.yaml
    run_name: agents/{agent}/seed{seed}
    args: [--seed_everything, "{seed}"]
    foreach: {agent: [raw, hard, soft, baseline, dual], seed: [1, 2, 3]}
  # 6. the report: tables, figures, the paper's claims against the measured numbers
  - name: report
    run: report --config configs/demo/report.yaml
