# gazeattn table1 --config configs/datasets/dada/table1.yaml (the last stage of its pipeline)
# Table I on DADA-2000 (Fang et al.)'s test split: DR(eye)VE (fused) and the intention-branched model, IB against
# it.
runs: [lightning_logs/dada/gaze/fusion, lightning_logs/dada/gaze/intention]
out: reports/dada/table1.md
