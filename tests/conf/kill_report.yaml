# tests/conf/kill_pipeline.yaml's report: its runs, after configs/demo/report.yaml
gaze_runs: [gaze/rgb_branch, gaze/flow_branch, gaze/intention]
agents: [raw, hard]
seeds: [1]
mask_frame: 5
attribution: null   # the miniature pipeline has no attribution stage
