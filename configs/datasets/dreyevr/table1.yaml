# gazeattn table1 --config configs/datasets/dreyevr/table1.yaml (the last stage of its pipeline)
# Table I on DReyeVR recordings (VR eye tracking in CARLA)'s test split: DR(eye)VE (fused) and the
# intention-branched model, IB against it.
runs: [lightning_logs/dreyevr/gaze/fusion, lightning_logs/dreyevr/gaze/intention]
out: reports/dreyevr/table1.md
