# gazeattn drive --config configs/study/drive.yaml --config configs/study/drive_seeds.yaml (configs/study/seeds.yaml's
# drive): the study's closed loop for every agent of the largest size, every seed (1-20), the expert and the
# blind agent, in a folder of its own (the study's drive keeps seeds 1-5).
out: lightning_logs/study/drive_seeds
