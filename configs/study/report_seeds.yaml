# gazeattn study-report --config configs/study/report.yaml --config configs/study/report_seeds.yaml
# (configs/study/seeds.yaml's report): every agent at the largest size, 20 seeds each, Table III from their drive
# (drive_seeds); no attribution (the study's report has it, for seeds 1-5).
out: reports/study_seeds
seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
sizes: [240]
drive_run: drive_seeds
attribution: null
rows_out: reports/study_seeds/rows
