"""One row of a table's comparison of agent a with agent b: means, difference, interval, PoI and verdict.

`compare` is what a table calls: it runs `difference_interval` (one- or two-level), the probability of
improvement over per-seed values, and the claim's `verdict` (on the relative interval for the margin
claims, the absolute one for the sign claims). Given one run per group (one array of items each) it
resamples the items alone (`item_difference_interval`, `paired` where both runs scored the same items) and
its probability of improvement is over items (`item_improvement`); `level` says which of the three it was.
`Comparison.cell` prints the difference the same way in every table: "-5.4% [-12.1%, +1.3%]" (relative) or
"-0.00302 [-0.00514, +0.000810]" (absolute); `to_decide` is `seeds_to_decide`'s sentence on the row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gazeattn.stats.bootstrap import EXACT_ITEMS, difference_interval, item_difference_interval
from gazeattn.stats.improvement import item_improvement, probability_of_improvement
from gazeattn.stats.samples import Runs, is_hierarchical, seed_means
from gazeattn.stats.verdicts import MARGIN_CLAIMS, Claim, seeds_needed, seeds_to_decide, verdict

__all__ = ["Comparison", "compare", "LEVELS"]

LEVELS = ("seeds", "two-level", "two-level paired", "items")  # per-seed scalars; seeds then their items (paired:
# the same items for every seed of both groups, drawn together); one run's items alone


def _signed(value: float, relative: bool, digits: int, decimals: int | None = None) -> str:
    if math.isnan(value):
        return "n/a"
    if relative:
        text = f"{100 * value:+.{digits}f}%"
    else:
        text = f"{value:+.{decimals}f}" if decimals is not None else f"{value:+.{digits + 2}g}"
    return "+" + text[1:] if text.startswith("-") and float(text.rstrip("%")) == 0 else text  # rounding noise: "+0"


@dataclass(frozen=True)
class Comparison:
    """a against b: means, a - b and (a - b) / mean_b with intervals, P(a improves on b), the verdict; the claim
    judged, and what was resampled (`level`) with the count per group (`n_a`, `n_b`: seeds, or items)."""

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
    claim: str = "below"
    margin: float = 0.10
    higher_is_better: bool = False
    level: str = "seeds"
    n_a: int = 0
    n_b: int = 0
    unit: str = "seeds"

    def cell(self, *, relative: bool = True, digits: int = 1, decimals: int | None = None) -> str:
        """The difference and its interval as a markdown cell, e.g. '-5.4% [-12.1%, +1.3%]'; absolute ones with
        digits + 2 significant digits, or a fixed number of `decimals` ('-50 [-100, +25]')."""
        parts = (self.rel_diff, self.rel_low, self.rel_high) if relative else (self.diff, self.low, self.high)
        point, low, high = (_signed(v, relative, digits, decimals) for v in parts)
        return f"{point} [{low}, {high}]"

    def _judged(self) -> tuple[float, tuple[float, float], dict]:
        """The estimate and interval the verdict reads (relative for margin claims), and the claim's options."""
        relative = self.claim in MARGIN_CLAIMS
        estimate = self.rel_diff if relative else self.diff
        interval = (self.rel_low, self.rel_high) if relative else (self.low, self.high)
        return estimate, interval, {"margin": self.margin, "higher_is_better": self.higher_is_better}

    def seeds_needed(self) -> int | None:
        """`seeds_needed` of the row: seeds (items, for `level` items) per group that would decide it."""
        estimate, interval, options = self._judged()
        return seeds_needed(estimate, interval, min(self.n_a, self.n_b), self.claim, **options)

    def to_decide(self) -> str:
        """`seeds_to_decide`'s sentence on the row."""
        estimate, interval, options = self._judged()
        return seeds_to_decide(estimate, interval, min(self.n_a, self.n_b), self.claim, unit=self.unit, **options)


def _one_run_each(a: Runs, b: Runs) -> bool:
    return is_hierarchical(a, "a") and is_hierarchical(b, "b") and len(a) == 1 and len(b) == 1


def compare(
    name: str, a: Runs, b: Runs, *, claim: Claim = "below", margin: float = 0.10, higher_is_better: bool = False,
    paired: bool = False, items: str = "items", confidence: float = 0.95, n_resamples: int = 10_000,
    method: str = "percentile", seed: int = 0, exact_items: int = EXACT_ITEMS,
) -> Comparison:
    """Compare groups a and b (per-seed scalars, per-seed items, or one run's items each) and judge `claim` about
    a - b; `paired`: the runs (one each) or every seed of both scored the same items, in the same order;
    `items` names them (e.g. "test frames")."""
    options = {"confidence": confidence, "n_resamples": n_resamples, "seed": seed, "exact_items": exact_items}
    if _one_run_each(a, b):
        (x,), (y,) = a, b
        d = item_difference_interval(x, y, paired=paired, **options)
        poi = item_improvement(x, y, paired=paired, higher_is_better=higher_is_better)
        level, n_a, n_b, unit = "items", len(x), len(y), items
    else:
        d = difference_interval(a, b, paired=paired, method=method, **options)
        poi = probability_of_improvement(seed_means(a, "a"), seed_means(b, "b"), higher_is_better=higher_is_better)
        level = ("two-level paired" if paired else "two-level") if is_hierarchical(a, "a") else "seeds"
        n_a, n_b, unit = d.n_a, d.n_b, "seeds"
    interval = (d.rel_low, d.rel_high) if claim in MARGIN_CLAIMS else (d.low, d.high)
    return Comparison(
        name, d.mean_a, d.mean_b, d.diff, d.rel_diff, d.low, d.high, d.rel_low, d.rel_high, poi,
        verdict(interval, claim, margin=margin, higher_is_better=higher_is_better),
        claim, margin, higher_is_better, level, n_a, n_b, unit,
    )
