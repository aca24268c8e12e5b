"""Where a validation curve stops improving: the rule that says an agent (or a gaze model) has converged.

A curve is one seed's validations, (steps, values), steps strictly increasing, lower better (an error).
- `plateau_step`: the first validation step s after which no later value is more than `tolerance` (relative)
  below the best value up to s: training on past s bought at most that much.
- `converged`: whether the run's last `window` share of steps improved its best by at most `tolerance` (the
  rule "no gain beyond 1% over the last 20% of steps"); a run that fails it stopped before its plateau.
- `plateau_value`: the mean value over that last window, the run's error at its plateau.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from gazeattn.errors import GazeattnError
from gazeattn.stats.samples import finite

__all__ = ["plateau_step", "converged", "plateau_value"]

TOLERANCE = 0.01  # a gain of at most 1% of the error counts as none
WINDOW = 0.2  # the share of the run's steps, at its end, that must show no more gain


def _curve(steps: ArrayLike, values: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    s, v = finite(steps, "steps"), finite(values, "values")
    if s.ndim != 1 or s.shape != v.shape or s.size < 2:
        raise GazeattnError(f"a curve needs 1-D steps and values of one length, at least 2, got {s.shape}, {v.shape}")
    if (np.diff(s) <= 0).any():
        raise GazeattnError("steps must be strictly increasing")
    return s, v


def plateau_step(steps: ArrayLike, values: ArrayLike, tolerance: float = TOLERANCE) -> float:
    """The first step after which no later value improves on the best so far by more than `tolerance`."""
    s, v = _curve(steps, values)
    best = np.minimum.accumulate(v)
    later = np.minimum.accumulate(v[::-1])[::-1]  # the best value from each point on
    after = np.append(later[1:], np.inf)  # the best strictly after each point
    done = after >= best * (1.0 - tolerance)
    return float(s[int(np.argmax(done))])  # the last point always qualifies


def _window_start(s: np.ndarray, window: float) -> int:
    if not 0.0 < window < 1.0:
        raise GazeattnError(f"window: a share of the steps in (0, 1), got {window}")
    start = s[-1] - window * (s[-1] - s[0])
    return int(np.searchsorted(s, start, side="left"))


def converged(steps: ArrayLike, values: ArrayLike, tolerance: float = TOLERANCE, window: float = WINDOW) -> bool:
    """Whether the best value of the last `window` of the steps is at most `tolerance` below the best before it."""
    s, v = _curve(steps, values)
    k = _window_start(s, window)
    if k == 0:
        raise GazeattnError("the window holds every validation: validate more often than the window's length")
    return bool(v[k:].min() >= v[:k].min() * (1.0 - tolerance))


def plateau_value(steps: ArrayLike, values: ArrayLike, window: float = WINDOW) -> float:
    """The mean value over the last `window` of the steps (the run's error at its plateau, if it `converged`)."""
    s, v = _curve(steps, values)
    return float(v[_window_start(s, window):].mean())
