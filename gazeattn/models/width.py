"""The width multiplier of every net: layer sizes scaled for small (demo) or full (paper) models."""

from __future__ import annotations


def scaled(channels: int, width: float) -> int:
    """Channel (or unit) count `channels` scaled by the width multiplier, rounded, at least 1."""
    return max(1, round(channels * width))
