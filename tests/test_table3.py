"""Table III: per agent mean ± std over seeds of success, completion and driving score; km per infraction; order."""

from __future__ import annotations

import csv
import json
import math

import pytest

from gazeattn.cli import main
from gazeattn.driving.agents import ExpertAgent
from gazeattn.driving.runner import run_episodes
from gazeattn.driving.suite import Condition, Suite
from gazeattn.reports.table3 import summarise
from gazeattn.synthetic.config import CilSpec
from gazeattn.synthetic.infractions import INFRACTIONS

NONE = dict.fromkeys(INFRACTIONS, 0)


def line(agent, seed, task, cond, success, rc, dist, **inf):
    return {"agent": agent, "agent_seed": seed, "run": f"{agent}{seed}", "task": task, "condition": cond, "pair": 0,
            "success": success, "route_completion": rc, "distance": dist, "infractions": {**NONE, **inf}}


LINES = [
    line("blind", None, "straight", "training", False, 20.0, 40.0),
    line("hard", 2, "straight", "training", True, 100.0, 100.0, red_light=1),
    line("hard", 2, "one_turn", "training", False, 50.0, 60.0, collision_vehicle=1, sidewalk=2),
    line("hard", 1, "straight", "training", True, 100.0, 120.0),
    line("hard", 1, "one_turn", "training", True, 100.0, 150.0),
    line("expert", None, "one_turn", "training", True, 100.0, 150.0),
    line("expert", None, "straight", "training", True, 100.0, 130.0),
]


def test_hand_computed_rows_in_order():
    table = summarise(LINES)
    assert [e["agent"] for e in table] == ["expert", "hard", "blind"]
    hard = table[1]
    assert (hard["seeds"], hard["seed_list"], hard["episodes"]) == (2, "1 2", 4)
    # seed 1: both succeed, completion 100, score 1; seed 2: 1 of 2, completion 75, score (0.7 + 0.5 * 0.6) / 2 = 0.5
    assert hard["success_rate_mean"] == 75.0 and hard["success_rate_std"] == pytest.approx(math.sqrt(2 * 25.0**2))
    assert hard["success_straight_training_mean"] == 100.0 and hard["success_straight_training_std"] == 0.0
    assert hard["success_one_turn_training_mean"] == 50.0
    assert hard["route_completion_mean"] == 87.5 and hard["route_completion_std"] == pytest.approx(12.5 * math.sqrt(2))
    assert hard["driving_score_mean"] == pytest.approx(0.75) and hard["driving_score_std"] == pytest.approx(0.25 * math.sqrt(2))
    assert hard["km"] == pytest.approx(0.43)  # 100 + 60 + 120 + 150 m, pooled over seeds
    assert hard["km_per_red_light"] == pytest.approx(0.43) and hard["km_per_sidewalk"] == pytest.approx(0.215)
    assert hard["km_per_collision_other"] == math.inf
    blind = table[2]
    assert blind["success_rate_mean"] == 0.0 and blind["driving_score_mean"] == pytest.approx(0.2)
    assert math.isnan(blind["success_one_turn_training_mean"])  # it drove no one_turn episode


def test_the_experts_row_is_what_run_episode_measured(tmp_path, capsys):
    suite = Suite(tasks=["straight"], conditions=[Condition("new_town", "Town02", ["ClearNoon"])], episodes=2)
    camera = CilSpec(width=40, height=20, hires_width=40, hires_height=20)
    results = [{**r, "agent_seed": None, "run": "expert"} for r in run_episodes(suite.plan(), ExpertAgent(), 0, camera)]
    results += [{**r, "agent": "blind", "run": "blind", "success": False, "route_completion": 10.0}
                for r in results]
    path = tmp_path / "episodes.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in results))
    assert main(["table3", f"--episodes=[{tmp_path}]", f"--out={tmp_path / 'table3.md'}"]) == 0
    with open(tmp_path / "table3.csv", newline="") as f:
        rows = {r["agent"]: r for r in csv.DictReader(f)}
    expert = rows["expert"]
    assert float(expert["success_rate_mean"]) == 100.0 and float(expert["route_completion_mean"]) == 100.0
    assert float(expert["km"]) == pytest.approx(sum(r["distance"] for r in results[:2]) / 1000.0)
    assert float(expert["driving_score_mean"]) == 1.0 and float(rows["blind"]["driving_score_mean"]) == 0.1
    text = (tmp_path / "table3.md").read_text()
    assert text == capsys.readouterr().out
    assert "| expert | 1 | 100 ± 0 |" in text and "| blind | 1 | 0 ± 0 |" in text
    assert main(["table3", f"--episodes=[{tmp_path / 'none'}]"]) == 2
