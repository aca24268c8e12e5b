"""torchmetrics `Metric`s over the saliency functions: the mean per-image score over every counted image.

All share one update signature, so a `MetricCollection` can be called with keyword arguments:
`update(preds, target, fixations=None, valid=None, baseline=None)`, maps (B, H, W), `fixations`
(B, H, W) bool, `valid` (B,) bool (False: an empty frame, or a frame outside the evaluated subset),
`baseline` (H, W) or (B, H, W) for the information gain. Each metric uses what it needs. Fixation-based
metrics (NSS, IG, AUC-Judd) also skip images without a fixated pixel, where they are undefined.
States are a float64 sum and an image count, both `dist_reduce_fx="sum"`, so they are exact under DDP.
Their names carry the metric's name, so a MetricCollection never puts two different metrics into one
compute group. compute() is NaN before any image was counted.
`FrameScores` keeps each image's KLD and CC instead of their sums (what the tables' intervals resample).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat

from gazeattn.metrics import functional as F

__all__ = [
    "KLDivergence", "CorrelationCoefficient", "NSS", "Similarity", "InformationGain", "AUCJudd", "FrameScores",
]


class _ImageMean(Metric):
    """Mean over counted images of a per-image score (B,) computed from the update's arguments."""

    is_differentiable = False
    full_state_update = False
    name: str
    needs: tuple[str, ...] = ()

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_state(f"{self.name}_sum", torch.tensor(0.0, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state(f"{self.name}_count", torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")

    def score(self, preds: Tensor, target: Tensor, fixations: Tensor, baseline: Tensor) -> Tensor:
        """Per-image scores (B,)."""
        raise NotImplementedError

    def update(
        self,
        preds: Tensor,
        target: Tensor,
        fixations: Tensor | None = None,
        valid: Tensor | None = None,
        baseline: Tensor | None = None,
    ) -> None:
        """Add the scores of a batch of predicted maps (B, H, W) against its ground truth."""
        given = {"fixations": fixations, "baseline": baseline}
        for arg in self.needs:
            if given[arg] is None:
                raise ValueError(f"{arg}: {type(self).__name__} needs it, got None")
        if not isinstance(preds, Tensor) or preds.ndim != 3:
            raise ValueError(f"preds: expected a tensor of shape (B, H, W), got {getattr(preds, 'shape', type(preds))}")
        for arg, x in (("target", target), ("fixations", fixations)):
            if x is not None and x.shape != preds.shape:
                raise ValueError(f"{arg}: expected shape {tuple(preds.shape)} like preds, got {tuple(x.shape)}")
        keep = torch.ones(preds.shape[:1], dtype=torch.bool, device=preds.device)
        if valid is not None:
            if valid.shape != keep.shape:
                raise ValueError(f"valid: expected shape {tuple(keep.shape)} (one flag per map), got {tuple(valid.shape)}")
            keep = keep & valid.to(device=preds.device, dtype=torch.bool)
        if fixations is not None and "fixations" in self.needs:
            keep = keep & fixations.flatten(1).any(dim=1)
        if not bool(keep.all()):  # score only the counted images
            preds, target, fixations = (x[keep] if x is not None else None for x in (preds, target, fixations))
            if baseline is not None and baseline.ndim == 3:
                baseline = baseline[keep.to(baseline.device)]
        with torch.no_grad():
            scores = self.score(preds, target, fixations, baseline) if len(preds) else preds.new_zeros(0)
        setattr(self, f"{self.name}_sum", getattr(self, f"{self.name}_sum") + scores.double().sum())
        setattr(self, f"{self.name}_count", getattr(self, f"{self.name}_count") + scores.numel())

    def compute(self) -> Tensor:
        """Mean score over every counted image (scalar float32)."""
        return (getattr(self, f"{self.name}_sum") / getattr(self, f"{self.name}_count")).float()


class KLDivergence(_ImageMean):
    """Mean KL divergence D(target || preds) per image (lower is better); eps as `functional.kld`."""

    name = "kld"
    higher_is_better = False

    def __init__(self, eps: float = F.EPS, **kwargs) -> None:
        super().__init__(**kwargs)
        self.eps = eps

    def score(self, preds, target, fixations, baseline):
        return F.kld(preds, target, self.eps)


class CorrelationCoefficient(_ImageMean):
    """Mean Pearson correlation coefficient between predicted and ground-truth maps."""

    name = "cc"
    higher_is_better = True

    def score(self, preds, target, fixations, baseline):
        return F.cc(preds, target)


class NSS(_ImageMean):
    """Mean normalised scanpath saliency of the predictions at the fixated pixels."""

    name = "nss"
    higher_is_better = True
    needs = ("fixations",)

    def score(self, preds, target, fixations, baseline):
        return F.nss(preds, fixations)


class Similarity(_ImageMean):
    """Mean similarity (histogram intersection) between predicted and ground-truth maps."""

    name = "sim"
    higher_is_better = True

    def score(self, preds, target, fixations, baseline):
        return F.sim(preds, target)


class InformationGain(_ImageMean):
    """Mean information gain (bits per fixation) of the predictions over a baseline map (the mean map)."""

    name = "ig"
    higher_is_better = True
    needs = ("fixations", "baseline")

    def __init__(self, eps: float = F.EPS, **kwargs) -> None:
        super().__init__(**kwargs)
        self.eps = eps

    def score(self, preds, target, fixations, baseline):
        return F.information_gain(preds, fixations, baseline.to(preds.device), self.eps)


class AUCJudd(_ImageMean):
    """Mean AUC-Judd of the predictions against the fixated pixels."""

    name = "auc_judd"
    higher_is_better = True
    needs = ("fixations",)

    def score(self, preds, target, fixations, baseline):
        return F.auc_judd(preds, fixations)


class FrameScores(Metric):
    """Each image's KLD and CC (float64, as `KLDivergence` and `CorrelationCoefficient` score it), with integer
    labels per image (e.g. its position in the loader, its driving flag), gathered over processes: rank 0's
    images, then rank 1's, ..."""

    is_differentiable = False
    full_state_update = False
    scores = ("kld", "cc")

    def __init__(self, labels: tuple[str, ...] = (), eps: float = F.EPS, **kwargs) -> None:
        super().__init__(**kwargs)
        self.eps = eps
        self.labels = tuple(labels)
        for name in (*self.scores, *self.labels):
            self.add_state(name, default=[], dist_reduce_fx="cat")

    def update(self, preds: Tensor, target: Tensor, **labels: Tensor) -> None:
        """Add (B, H, W) predicted and ground-truth maps, and a (B,) integer tensor for each of the labels."""
        if set(labels) != set(self.labels):
            raise ValueError(f"labels: expected {sorted(self.labels)}, got {sorted(labels)}")
        with torch.no_grad():
            self.kld.append(F.kld(preds.detach(), target.detach(), self.eps).double().reshape(-1))
            self.cc.append(F.cc(preds.detach(), target.detach()).double().reshape(-1))
        for name, values in labels.items():
            getattr(self, name).append(values.detach().long().reshape(-1))

    def compute(self) -> dict[str, Tensor]:
        """{kld, cc, *labels}: (N,) per image, in the order the images came."""
        return {name: dim_zero_cat(getattr(self, name)) for name in (*self.scores, *self.labels)}

    def arrays(self) -> dict[str, np.ndarray]:
        """`compute()` as (N,) numpy arrays, N = 1 included (torchmetrics squeezes a one-element result to 0-d)."""
        return {name: value.cpu().numpy().reshape(-1) for name, value in self.compute().items()}
