"""Balanced route planning (CilSpec.balance_turns): every stream's junctions turn left, right and straight alike."""

from collections import Counter

import numpy as np
import pytest

from gazeattn.synthetic import CilSpec, Mount, Population
from gazeattn.synthetic.episodes import cil_stream
from gazeattn.synthetic.route import plan_route
from gazeattn.synthetic.town import build_town
from gazeattn.vocab import COMMAND_INDEX, COMMAND_TO_CIL_CODE

TURNS = [COMMAND_INDEX[c] for c in ("left", "right", "straight")]


def plan_counts(town: str, seed: int, balance: bool, routes: int = 8) -> tuple[Counter, dict | None]:
    """Junction commands of `routes` routes of 250 m planned from one generator, and the tally when balancing."""
    tw, rng = build_town(town, 0), np.random.default_rng(seed)
    tally: dict[int, int] | None = {} if balance else None
    counts: Counter = Counter()
    for _ in range(routes):
        counts.update(j.command for j in plan_route(tw, rng, 250.0, tally=tally).junctions)
    return counts, tally


@pytest.mark.parametrize("town", ["Town01", "Town02"])
def test_balanced_plan_gives_each_turn_a_third(town):
    worst_uniform = 1.0
    for seed in range(5):
        counts, tally = plan_counts(town, seed, balance=True)
        n = sum(counts.values())
        assert tally == dict(counts)  # the tally holds exactly the junctions the routes kept
        assert 17 <= n <= 23  # 8 routes of 250 m cross 2-3 junctions each
        # measured: shares 0.28-0.33 (T-junctions on the edge of the grid allow only two of the three moves)
        assert max(counts[c] for c in TURNS) - min(counts[c] for c in TURNS) <= 2
        assert min(counts[c] for c in TURNS) / n >= 0.27
        uniform, _ = plan_counts(town, seed, balance=False)
        worst_uniform = min(worst_uniform, min(uniform[c] for c in TURNS) / sum(uniform.values()))
    # the same plans drawn uniformly: one of the five seeds gives a turn 0% (Town02) or 6% (Town01) of junctions
    assert worst_uniform < 0.1


def test_balance_turns_reaches_every_command_of_a_short_stream():
    spec = CilSpec(width=32, height=16, hires_width=32, hires_height=16, route_m=(150.0, 350.0), balance_turns=True)
    rows = [row for _, _, row in cil_stream("t", "Town01", spec, Mount(), Population((0, 0), (0, 0)), 0, 800)]
    codes = np.array([r[24] for r in rows])
    starts = [int(c) for i, c in enumerate(codes) if i == 0 or c != codes[i - 1]]  # one per command segment
    driven = Counter(starts)
    # measured: 800 frames (3 episodes) drive 2 left, 2 right and 1 straight junctions
    turns = [driven[int(COMMAND_TO_CIL_CODE[c])] for c in TURNS]
    assert min(turns) >= 1 and max(turns) - min(turns) <= 1
