# gazeattn drive --config configs/study/drive.yaml --config configs/study/drive_methods.yaml (configs/study/
# methods.yaml's drive): the study's closed loop for every agent of the largest size, the gaze methods' among
# them, the expert and the blind agent, in a folder of its own (the study's drive keeps its own).
out: lightning_logs/study/drive_methods
