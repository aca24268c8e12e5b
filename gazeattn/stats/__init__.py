"""The project's statistics, the one place where seeds' results become confidence intervals and verdicts.

Every table and report calls these; none computes its own interval. Lower is better for every error of
the project, so `higher_is_better=False` is the default wherever direction matters.
- `bootstrap`: intervals of a group's mean and of the difference of two groups' means; per-seed scalars
  through scipy.stats.bootstrap, per-seed items (frames, episodes) through a two-level bootstrap.
- `improvement`: rliable's probability of improvement and its stratified bootstrap interval.
- `verdicts`: "supported" / "contradicted" / "undecided at this size" for a claim (the rules' table is
  there), and how many seeds would decide an undecided one.
- `curves`: learning speed from validation curves (steps to a threshold, area under the curve).
- `comparison`: `compare` and the `Comparison` row that tables print with `Comparison.cell`.
"""

from gazeattn.stats.bootstrap import DifferenceInterval, Estimate, difference_interval, mean_interval
from gazeattn.stats.comparison import Comparison, compare
from gazeattn.stats.curves import area_interval, area_under_curve, steps_to_threshold, threshold_interval
from gazeattn.stats.improvement import improvement_interval, probability_of_improvement
from gazeattn.stats.verdicts import CLAIMS, VERDICTS, Claim, seeds_needed, seeds_to_decide, verdict

__all__ = [
    "Estimate",
    "DifferenceInterval",
    "mean_interval",
    "difference_interval",
    "probability_of_improvement",
    "improvement_interval",
    "Claim",
    "CLAIMS",
    "VERDICTS",
    "verdict",
    "seeds_needed",
    "seeds_to_decide",
    "steps_to_threshold",
    "area_under_curve",
    "threshold_interval",
    "area_interval",
    "Comparison",
    "compare",
]
