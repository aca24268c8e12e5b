# gazeattn table1 --config configs/datasets/bdda/table1.yaml (the last stage of its pipeline)
# Table I on BDD-A (Xia et al.)'s test split: DR(eye)VE (fused) and the intention-branched model, IB against it.
runs: [lightning_logs/bdda/gaze/fusion, lightning_logs/bdda/gaze/intention]
out: reports/bdda/table1.md
