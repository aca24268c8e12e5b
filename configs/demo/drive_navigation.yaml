# gazeattn drive --config configs/demo/drive.yaml --config configs/demo/drive_navigation.yaml: the demo
# pipeline's second drive stage, into the same episodes.jsonl (Table III reads the cells the lines cover).
# CoRL2017's two long tasks, navigation (one junction after another to the goal) and navigation_dynamic (the
# same with traffic: CoRL2017's 20 vehicles and 50 pedestrians in Town01), one episode each per agent in the
# training condition only: a navigation episode is 3-5x a short one, and every condition of both would add
# ~12 minutes to the demo on 2 cores (measured: these 34 episodes ~185 s on an AMD EPYC, fp32). The paper
# config drives all four tasks in all four conditions, 25 episodes each.
tasks: [navigation, navigation_dynamic]
conditions: [training]
episodes: 1
