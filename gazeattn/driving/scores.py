"""Scores of driven episodes: CoRL2017's (success, completion, km between infractions) and the leaderboard's.

Driving score of an episode = route completion (0..1) x infraction penalty, the product of one coefficient
per infraction (pedestrian 0.50, vehicle 0.60, static layout 0.65, red light 0.70; docs/driving.md).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from gazeattn.synthetic.infractions import INFRACTIONS

__all__ = ["PENALTY", "infraction_penalty", "driving_score", "summarise"]

PENALTY = {"collision_pedestrian": 0.50, "collision_vehicle": 0.60, "collision_other": 0.65, "red_light": 0.70}


def infraction_penalty(infractions: dict[str, int]) -> float:
    """The leaderboard's penalty factor (0, 1] of an episode's infraction counts {kind: n}."""
    return float(np.prod([PENALTY[k] ** infractions.get(k, 0) for k in PENALTY]))


def driving_score(result: dict) -> float:
    """Route completion (0..1) x infraction penalty of one episode result."""
    return result["route_completion"] / 100.0 * infraction_penalty(result["infractions"])


def summarise(results: Iterable[dict]) -> dict[tuple[str, str], dict]:
    """Per (task, condition): episodes, success rate (%), mean route completion (%), mean driving score,
    km driven and km per infraction of each kind (inf when none)."""
    cells: dict[tuple[str, str], list[dict]] = {}
    for r in results:
        cells.setdefault((r["task"], r["condition"]), []).append(r)
    out = {}
    for key, rs in cells.items():
        km = sum(r["distance"] for r in rs) / 1000.0
        row = {
            "episodes": len(rs),
            "success_rate": 100.0 * float(np.mean([r["success"] for r in rs])),
            "route_completion": float(np.mean([r["route_completion"] for r in rs])),
            "driving_score": float(np.mean([driving_score(r) for r in rs])),
            "km": km,
        }
        for kind in INFRACTIONS:
            n = sum(r["infractions"][kind] for r in rs)
            row[f"km_per_{kind}"] = km / n if n else float("inf")
        out[key] = row
    return out
