"""One row of a table's comparison of agent a with agent b: means, difference, interval, PoI and verdict.

`compare` is what a table calls: it runs `difference_interval` (one- or two-level), the probability of
improvement over per-seed values, and the claim's `verdict` (on the relative interval for the margin
claims, the absolute one for the sign claims). `Comparison.cell` prints the difference the same way in
every table: "-5.4% [-12.1%, +1.3%]" (relative) or "-0.00302 [-0.00514, +0.000810]" (absolute).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gazeattn.stats.bootstrap import EXACT_ITEMS, difference_interval
from gazeattn.stats.improvement import probability_of_improvement
from gazeattn.stats.samples import Runs, seed_means
from gazeattn.stats.verdicts import MARGIN_CLAIMS, Claim, verdict

__all__ = ["Comparison", "compare"]


def _signed(value: float, relative: bool, digits: int) -> str:
    if math.isnan(value):
        return "n/a"
    return f"{100 * value:+.{digits}f}%" if relative else f"{value:+.{digits + 2}g}"


@dataclass(frozen=True)
class Comparison:
    """a against b: means, a - b and (a - b) / mean_b with intervals, P(a improves on b), the verdict."""

    name: str
    mean_a: float
    mean_b: float
    diff: float
    rel_diff: float
    low: float
    high: float
    rel_low: float
    rel_high: float
    prob_improvement: float
    verdict: str

    def cell(self, *, relative: bool = True, digits: int = 1) -> str:
        """The difference and its interval as a markdown cell, e.g. '-5.4% [-12.1%, +1.3%]'."""
        parts = (self.rel_diff, self.rel_low, self.rel_high) if relative else (self.diff, self.low, self.high)
        point, low, high = (_signed(v, relative, digits) for v in parts)
        return f"{point} [{low}, {high}]"


def compare(
    name: str, a: Runs, b: Runs, *, claim: Claim = "below", margin: float = 0.10, higher_is_better: bool = False,
    confidence: float = 0.95, n_resamples: int = 10_000, method: str = "percentile", seed: int = 0,
    exact_items: int = EXACT_ITEMS,
) -> Comparison:
    """Compare groups a and b (per-seed scalars or per-seed items) and judge `claim` about a - b."""
    d = difference_interval(
        a, b, confidence=confidence, n_resamples=n_resamples, method=method, seed=seed, exact_items=exact_items
    )
    interval = (d.rel_low, d.rel_high) if claim in MARGIN_CLAIMS else (d.low, d.high)
    poi = probability_of_improvement(seed_means(a, "a"), seed_means(b, "b"), higher_is_better=higher_is_better)
    return Comparison(
        name, d.mean_a, d.mean_b, d.diff, d.rel_diff, d.low, d.high, d.rel_low, d.rel_high, poi,
        verdict(interval, claim, margin=margin, higher_is_better=higher_is_better),
    )
