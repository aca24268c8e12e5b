"""The project's statistics, the one place where seeds' results become confidence intervals and verdicts.

Every table and report calls these; none computes its own interval. Lower is better for every error of
the project, so `higher_is_better=False` is the default wherever direction matters.
- `bootstrap`: intervals of a group's mean and of the difference of two groups' means; per-seed scalars
  through scipy.stats.bootstrap, per-seed items (frames, episodes) through a two-level bootstrap.
  One run per group (a single seed each) resamples its items alone: `item_mean_interval`,
  `item_difference_interval` (paired where both runs scored the same items); `group_mean_interval` takes
  either kind of group.
- `improvement`: rliable's probability of improvement and its stratified bootstrap interval; over one run's
  items, `item_improvement`.
- `verdicts`: "supported" / "contradicted" / "undecided at this size" for a claim (the rules' table is
  there), `combine` for a claim of several parts, and how many seeds would decide an undecided one.
- `curves`: learning speed from validation curves (steps to a threshold, area under the curve), and the
  comparison of two agents' speed.
- `comparison`: `compare` and the `Comparison` row that tables print with `Comparison.cell`.
- `design`: the variance components of a crossed seeds x episodes comparison (the closed loop), and the seeds
  and episodes a target interval would take.
"""

from gazeattn.stats.bootstrap import (
    DifferenceInterval,
    Estimate,
    difference_interval,
    group_mean_interval,
    item_difference_interval,
    item_mean_interval,
    mean_interval,
)
from gazeattn.stats.comparison import Comparison, compare
from gazeattn.stats.curves import (
    area_comparison,
    area_interval,
    area_under_curve,
    censored_steps,
    steps_comparison,
    steps_to_threshold,
    threshold_interval,
)
from gazeattn.stats.improvement import improvement_interval, item_improvement, probability_of_improvement
from gazeattn.stats.verdicts import (
    CLAIMS,
    CONTRADICTED,
    SUPPORTED,
    UNDECIDED,
    VERDICTS,
    Claim,
    combine,
    seeds_needed,
    seeds_to_decide,
    verdict,
)

__all__ = [
    "Estimate",
    "DifferenceInterval",
    "mean_interval",
    "difference_interval",
    "item_mean_interval",
    "item_difference_interval",
    "group_mean_interval",
    "probability_of_improvement",
    "improvement_interval",
    "item_improvement",
    "Claim",
    "CLAIMS",
    "VERDICTS",
    "SUPPORTED",
    "CONTRADICTED",
    "UNDECIDED",
    "verdict",
    "combine",
    "seeds_needed",
    "seeds_to_decide",
    "steps_to_threshold",
    "area_under_curve",
    "threshold_interval",
    "area_interval",
    "censored_steps",
    "steps_comparison",
    "area_comparison",
    "Comparison",
    "compare",
]
