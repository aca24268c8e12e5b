"""The convergence rule on hand-made curves: the plateau's step, the last-window test and the plateau's value."""

from __future__ import annotations

import numpy as np
import pytest

from gazeattn.errors import GazeattnError
from gazeattn.stats.plateau import converged, plateau_step, plateau_value

STEPS = np.arange(100, 1100, 100)  # ten validations, 100 to 1,000


def test_a_curve_that_flattens_has_its_plateau_where_later_gains_stop_exceeding_one_percent():
    # 1.0, 0.5, 0.3, 0.2, then 0.65% more in all: after 0.2 at step 400 no gain beyond 1%
    values = [1.0, 0.5, 0.3, 0.2, 0.1995, 0.1992, 0.199, 0.1989, 0.1988, 0.1987]
    assert plateau_step(STEPS, values) == 400
    assert plateau_step(STEPS, values, tolerance=0.001) == 900  # at 800 0.1989 -> 0.1987 is 0.1006%: one more
    assert converged(STEPS, values)  # the last 20% (steps 900-1,000: 0.1987) against 0.1989 before: 0.1%
    assert plateau_value(STEPS, values) == pytest.approx((0.1988 + 0.1987) / 2)


def test_a_curve_still_falling_has_not_converged_and_its_plateau_is_its_end():
    values = 1.0 - 0.05 * np.arange(10)  # 5 points of 1.0 a step: 11% of the value at the end
    assert not converged(STEPS, values)
    assert plateau_step(STEPS, values) == 1000


def test_noise_above_the_best_does_not_move_the_plateau():
    values = [0.5, 0.3, 0.2, 0.25, 0.21, 0.22, 0.2005, 0.23, 0.201, 0.24]  # never 1% below 0.2 again
    assert plateau_step(STEPS, values) == 300 and converged(STEPS, values)


def test_bad_curves_are_refused():
    with pytest.raises(GazeattnError, match="strictly increasing"):
        plateau_step([1, 1], [0.2, 0.1])
    with pytest.raises(GazeattnError, match="at least 2"):
        converged([1], [0.2])
    with pytest.raises(GazeattnError, match="window"):
        converged(STEPS, np.ones(10), window=1.0)
