"""Learning speed from the agents' validation curves (Figure 7's `val_curve.csv`): the paper's "the dual-branch
agent learns much more rapidly than all other agents".

Per agent, over its seeds (gazeattn.stats.curves, one-level bootstrap, 95%):
- steps to reach raw's final MAE (the mean over raw's seeds of each curve's last value);
- steps to reach `FLOOR_MULTIPLE` (0.5) times the image-blind floor (Table II's `blind_mean` MAE): the level at
  which an agent has clearly learned from the frames (the report's CLEAR_WIN);
- the area under the MAE curve over its steps, divided by the step range: the mean MAE over training.
A seed that never reaches a threshold makes the mean infinite ("never"; "≥ s" gives the interval's lower bound).
Then `FAST` (dual) against every other agent: its area and its steps to raw's final MAE below theirs; the claim
"dual learns faster" is supported when every one of these comparisons is (`combine`), contradicted when any is.
The floor threshold is shown, not judged: at a small size no agent may reach it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gazeattn.reports.blind import BLIND_AGENTS, blind_validation_errors
from gazeattn.reports.table2 import REFERENCE
from gazeattn.stats import (
    SUPPORTED,
    UNDECIDED,
    Comparison,
    Estimate,
    area_comparison,
    area_interval,
    area_under_curve,
    combine,
    steps_comparison,
    steps_to_threshold,
    threshold_interval,
)
from gazeattn.stats.curves import Curve

__all__ = ["FLOOR_MULTIPLE", "FAST", "Learning", "build", "markdown"]

FLOOR_MULTIPLE = 0.5
FAST = "dual"
JUDGED = ("area", "raw_final")  # the comparisons the claim is judged on


@dataclass
class Learning:
    """Thresholds {raw_final, floor}, per agent its seeds and {raw_final, floor, area} (an Estimate, a float for
    one seed, None where there is no threshold), and FAST against each other agent {area, raw_final, floor}."""

    thresholds: dict[str, float]
    seeds: dict[str, int]
    rows: dict[str, dict[str, Estimate | float | None]]
    versus: dict[str, dict[str, Comparison | None]] = field(default_factory=dict)
    curves_on: str = "test split"  # what the validation curves were measured on, in words

    def verdict(self) -> str | None:
        """The verdict on "FAST learns faster" (`combine` of the JUDGED comparisons; undecided, not supported, where
        some could not be made); None: nothing to judge."""
        parts = self.parts()
        if not parts:
            return None
        verdict = combine(c.verdict for c in parts)
        return UNDECIDED if self.unmade() and verdict == SUPPORTED else verdict

    def parts(self) -> list[Comparison]:
        """The JUDGED comparisons of FAST against each other agent."""
        return [v[k] for v in self.versus.values() for k in JUDGED if v.get(k) is not None]

    def unmade(self) -> list[str]:
        """The other agents FAST could not be compared with (fewer than 2 seeds' curves on a side)."""
        return [other for other, v in self.versus.items() if any(v.get(k) is None for k in JUDGED)]


def as_curve(points: Sequence[tuple[int, float]]) -> Curve:
    """A `read_curve` list of (step, value) as (steps, values) arrays."""
    steps, values = zip(*points, strict=True) if points else ((), ())
    return np.asarray(steps, np.float64), np.asarray(values, np.float64)


def _final(curves: Sequence[Curve]) -> float:
    return float(np.mean([v[-1] for _, v in curves]))


def _steps(curves: Sequence[Curve], threshold: float | None) -> Estimate | float | None:
    if threshold is None:
        return None
    if len(curves) == 1:
        return steps_to_threshold(*curves[0], threshold)
    return threshold_interval(curves, threshold)


@dataclass(frozen=True)
class CurveSplit:
    """What the agents' validation curves were measured on: `words` ("test" or "validation") and the image-blind
    floor there ({mse, mae}: Table II's on the test split, else the carved validation files')."""

    words: str
    split: str  # the curves' frames in words, for the learning-speed table
    floor: Mapping[str, float]


def curve_split(cil_root: str | Path, hold_out: int, test_floor: Mapping[str, float], speed_factor: float = 25.0,
                train_files: int | None = None) -> CurveSplit:
    """The split of the curves of agents that held out `hold_out` training files for validation (0: the test
    split, whose floor is Table II's `test_floor`)."""
    if not hold_out:
        return CurveSplit("test", "test split", test_floor)
    floor = blind_validation_errors(cil_root, hold_out, speed_factor=speed_factor, train_files=train_files)
    return CurveSplit("validation", f"the last {hold_out} training files, held out", floor)


def build(curves: Mapping[str, Sequence[Sequence[tuple[int, float]]]], blind_mae: float | None = None,
          reference: str = REFERENCE, fast: str = FAST, curves_on: str = "test split") -> Learning:
    """Learning speed of each agent's curves ({agent: [one (step, value) list per seed]}, MAE); `blind_mae`: the
    image-blind floor on the curves' split (no floor threshold without it); thresholds from `reference`'s curves;
    `curves_on`: that split in words."""
    runs = {a: [as_curve(c) for c in cs if len(c) >= 2] for a, cs in curves.items() if a not in BLIND_AGENTS}
    whole = {a for a, cs in curves.items() if a in runs and len(runs[a]) == len(cs)}  # no seed's curve left out
    runs = {a: cs for a, cs in runs.items() if cs}
    thresholds: dict[str, float] = {}
    if reference in runs:
        thresholds["raw_final"] = _final(runs[reference])
    if blind_mae is not None and math.isfinite(blind_mae):
        thresholds["floor"] = FLOOR_MULTIPLE * blind_mae
    rows: dict[str, dict[str, Estimate | float | None]] = {}
    for agent, cs in runs.items():
        area = area_interval(cs) if len(cs) > 1 else area_under_curve(*cs[0])
        rows[agent] = {"raw_final": _steps(cs, thresholds.get("raw_final")),
                       "floor": _steps(cs, thresholds.get("floor")), "area": area}
    learning = Learning(thresholds, {a: len(cs) for a, cs in runs.items()}, rows, curves_on=curves_on)
    if fast in runs:
        for other, cs in runs.items():
            if other == fast:
                continue
            enough = len(runs[fast]) > 1 and len(cs) > 1
            # every seed's curve of both, in the seeds' order: seed k of both shares its training order
            paired = {"paired_seeds": {fast, other} <= whole and len(runs[fast]) == len(cs)}
            versus: dict[str, Comparison | None] = {
                "area": area_comparison(f"{fast} vs {other} area", runs[fast], cs, **paired) if enough else None}
            for key, threshold in thresholds.items():
                versus[key] = (steps_comparison(f"{fast} vs {other} steps to {key}", runs[fast], cs, threshold,
                                                **paired) if enough else None)
            learning.versus[other] = versus
    return learning


def _steps_cell(value: Estimate | float | None) -> str:
    if value is None:
        return "n/a"
    if not isinstance(value, Estimate):
        return "never (1 seed)" if math.isinf(value) else f"{value:.0f} (1 seed)"
    if math.isinf(value.value):
        return "never" if math.isinf(value.low) else f"≥ {value.low:.0f} (some seed never)"
    return f"{value.value:.0f} [{value.low:.0f}, {value.high:.0f}]"


def _area_cell(value: Estimate | float | None) -> str:
    if value is None:
        return "n/a"
    if not isinstance(value, Estimate):
        return f"{value:.4f} (1 seed)"
    return value.cell(4)


def _versus_cell(c: Comparison | None, relative: bool) -> str:
    if c is None:
        return "n/a (fewer than 2 seeds)"
    return (c.cell() if relative else c.cell(relative=False, decimals=0)) + f" {c.verdict}"


def markdown(learning: Learning) -> str:
    """The learning-speed table (each agent) and FAST against each other agent, with the thresholds in words."""
    t = learning.thresholds
    raw_final = f"raw's final MAE ({t['raw_final']:.4f})" if "raw_final" in t else "raw's final MAE (no raw runs)"
    floor = (f"{FLOOR_MULTIPLE:g}x the image-blind floor ({t['floor']:.4f})" if "floor" in t
             else f"{FLOOR_MULTIPLE:g}x the image-blind floor (not given)")
    head = ["Agent", "seeds", f"steps to {raw_final}", f"steps to {floor}", "area under the MAE curve (mean MAE)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for agent, row in learning.rows.items():
        lines.append("| " + " | ".join([agent, str(learning.seeds[agent]), _steps_cell(row["raw_final"]),
                                        _steps_cell(row["floor"]), _area_cell(row["area"])]) + " |")
    text = (f"Learning speed from the validation curves ({learning.curves_on}; mean over seeds with its 95% interval, "
            "percentile bootstrap over seeds)\n\n" + "\n".join(lines) + "\n")
    if learning.versus:
        head = ["dual against", "area (relative)", "steps to raw's final MAE", "steps to the floor threshold"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for other, v in learning.versus.items():
            lines.append("| " + " | ".join([other, _versus_cell(v.get("area"), True),
                                            _versus_cell(v.get("raw_final"), False) if "raw_final" in t else "n/a",
                                            _versus_cell(v.get("floor"), False) if "floor" in t else "n/a"]) + " |")
        text += ("\nThe dual agent against each other agent: the difference (dual − other) with its 95% interval "
                 "(the t interval over seeds, paired by seed where both ran the same seeds; fewer than 3 seeds a "
                 "side: too few seeds) and the verdict on \"dual's is below\" (a seed that never reaches a "
                 "threshold counts at its last validation step, a lower bound; a verdict such a bound could have "
                 "made is withheld, and so is any count of seeds to decide it). \"dual "
                 "learns faster\" is judged on the area and the steps to raw's final MAE against every other "
                 f"agent: {learning.verdict() or 'nothing to judge'}.\n\n" + "\n".join(lines) + "\n")
    return text
