# gazeattn table3 --config configs/paper/table3_nocrash.yaml: Table III of the NoCrash-style drive
# (configs/paper/drive_nocrash.yaml)
episodes: [lightning_logs/paper/drive_nocrash]
out: reports/paper/table3_nocrash.md
