"""Saliency and control metrics (torchmetrics)."""

from gazeattn.metrics.control import TaskWeightedMAE, TaskWeightedMSE
from gazeattn.metrics.saliency import (
    NSS,
    AUCJudd,
    CorrelationCoefficient,
    InformationGain,
    KLDivergence,
    Similarity,
)

__all__ = [
    "KLDivergence",
    "CorrelationCoefficient",
    "NSS",
    "Similarity",
    "InformationGain",
    "AUCJudd",
    "TaskWeightedMSE",
    "TaskWeightedMAE",
]
