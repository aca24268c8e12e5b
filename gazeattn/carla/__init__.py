"""The trained agents in a real CARLA: a leaderboard agent with the gaze model in the loop (docs/carla.md).

`agent.py` is the leaderboard's entry (`--agent gazeattn/carla/agent.py`), `driver.py` what it does at each
tick, `road_option.py` the route's commands, `preprocess.py` the cameras and their frames. Only `agent.py`
imports `carla` and the leaderboard, and only where they are installed (`pip install -e .[carla]`).
"""
