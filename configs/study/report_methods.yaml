# gazeattn study-report --config configs/study/report.yaml --config configs/study/report_methods.yaml
# (configs/study/methods.yaml's report): the paper's raw, hard, dual and dual_raw beside the six gaze methods at
# the largest size, 5 seeds each, Table II against raw (offline) and Table III from their drive (drive_methods).
out: reports/study_methods
agents: [raw, hard, dual, dual_raw, gmd, agil, visarl, cgl, gabril, gril]
sizes: [240]
drive_run: drive_methods
attribution: null
rows_out: reports/study_methods/rows
