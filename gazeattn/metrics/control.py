"""Task-weighted control errors over (steer, throttle, brake, speed), the agents' loss and Table II metrics.

Default weights after Codevilla et al. (2018): inside the branch loss (weight 0.95) the controls are
weighted steer 0.5, throttle 0.45, brake 0.05; the speed head has weight 0.05. Flattened per task:
value = 0.95 * (0.5 e_steer + 0.45 e_throttle + 0.05 e_brake) + 0.05 e_speed, so the weights
(0.475, 0.4275, 0.0475, 0.05) sum to 1. Any other 4 weights can be given (they are used as given).
A frame's task-weighted error is sum_k w_k e_k, so each metric is the mean of its frames' (`FrameErrors`).
`GroupedControlErrors` keeps both metrics per group of frames (a town, a command), updated by a group index.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat

from gazeattn.vocab import TASKS

__all__ = [
    "TASKS",
    "CODEVILLA_WEIGHTS",
    "task_weighted_mse",
    "task_weighted_mae",
    "TaskWeightedMSE",
    "TaskWeightedMAE",
    "control_results",
    "GroupedControlErrors",
    "FrameErrors",
]

BRANCH_WEIGHT, SPEED_WEIGHT = 0.95, 0.05
CONTROL_WEIGHTS = (0.5, 0.45, 0.05)  # steer, throttle, brake inside the branch loss
CODEVILLA_WEIGHTS = (*(BRANCH_WEIGHT * w for w in CONTROL_WEIGHTS), SPEED_WEIGHT)


def _check(preds: Tensor, target: Tensor) -> None:
    if preds.ndim != 2 or preds.shape[1] != len(TASKS):
        raise ValueError(f"preds: expected shape (B, 4) of {', '.join(TASKS)}, got {tuple(preds.shape)}")
    if target.shape != preds.shape:
        raise ValueError(f"target: expected shape {tuple(preds.shape)} like preds, got {tuple(target.shape)}")


def _weights(weights: Sequence[float] | Tensor, like: Tensor) -> Tensor:
    w = torch.as_tensor(weights, dtype=like.dtype, device=like.device)
    if w.shape != (len(TASKS),):
        raise ValueError(f"weights: expected 4 values for {', '.join(TASKS)}, got shape {tuple(w.shape)}")
    return w


def _task_weighted(err: Tensor, weights: Sequence[float] | Tensor, per_task: bool) -> Tensor:
    per = err.mean(dim=0)
    return per if per_task else (per * _weights(weights, per)).sum()


def task_weighted_mse(
    preds: Tensor, target: Tensor, weights: Sequence[float] | Tensor = CODEVILLA_WEIGHTS, per_task: bool = False
) -> Tensor:
    """Scalar sum_k w_k mean_b (preds - target)^2 over (B, 4); per_task=True gives the (4,) unweighted MSEs."""
    _check(preds, target)
    return _task_weighted((preds - target).square(), weights, per_task)


def task_weighted_mae(
    preds: Tensor, target: Tensor, weights: Sequence[float] | Tensor = CODEVILLA_WEIGHTS, per_task: bool = False
) -> Tensor:
    """Scalar sum_k w_k mean_b |preds - target| over (B, 4); per_task=True gives the (4,) unweighted MAEs."""
    _check(preds, target)
    return _task_weighted((preds - target).abs(), weights, per_task)


class _TaskWeighted(Metric):
    """Sum of per-task errors and a sample count; compute = weighted mean over all samples seen."""

    is_differentiable = False
    higher_is_better = False
    full_state_update = False
    kind: str  # "se" or "ae"; also names the states

    def __init__(self, weights: Sequence[float] = CODEVILLA_WEIGHTS, **kwargs) -> None:
        super().__init__(**kwargs)
        self.weights = tuple(float(w) for w in weights)
        if len(self.weights) != len(TASKS):
            raise ValueError(f"weights: expected 4 values for {', '.join(TASKS)}, got {len(self.weights)}")
        # state names carry the error type, so a MetricCollection never merges MSE and MAE compute groups
        self.add_state(f"{self.kind}_sum", torch.zeros(len(TASKS), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state(f"{self.kind}_count", torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")

    def update(self, preds: Tensor, target: Tensor) -> None:
        """Add a batch of predictions and targets (B, 4): steer, throttle, brake, speed."""
        _check(preds, target)
        diff = preds.detach() - target.detach()
        err = diff.square() if self.kind == "se" else diff.abs()
        setattr(self, f"{self.kind}_sum", getattr(self, f"{self.kind}_sum") + err.sum(dim=0).double())
        setattr(self, f"{self.kind}_count", getattr(self, f"{self.kind}_count") + preds.shape[0])

    def compute_per_task(self) -> dict[str, Tensor]:
        """Unweighted mean error per task over every sample seen (synced over processes like compute)."""
        with self.sync_context(
            dist_sync_fn=self.dist_sync_fn, should_sync=self._to_sync, should_unsync=self._should_unsync
        ):
            per = getattr(self, f"{self.kind}_sum") / getattr(self, f"{self.kind}_count")
        return {name: per[i].float() for i, name in enumerate(TASKS)}

    def compute(self) -> Tensor:
        """Task-weighted mean error over every sample seen (scalar)."""
        per = getattr(self, f"{self.kind}_sum") / getattr(self, f"{self.kind}_count")
        return (per * torch.tensor(self.weights, dtype=per.dtype, device=per.device)).sum().float()


class TaskWeightedMSE(_TaskWeighted):
    """Task-weighted mean squared error over (B, 4) steer, throttle, brake, speed (Table II, the agents' loss)."""

    kind = "se"


class TaskWeightedMAE(_TaskWeighted):
    """Task-weighted mean absolute error over (B, 4) steer, throttle, brake, speed (Table II)."""

    kind = "ae"


def control_results(mse: TaskWeightedMSE, mae: TaskWeightedMAE) -> dict[str, float]:
    """{mse, mae, mse_<task>, mae_<task>} of a pair of metrics (synced over processes; NaN where they saw no
    frames), then both reset."""
    out: dict[str, float] = {}
    for kind, metric in (("mse", mse), ("mae", mae)):
        with warnings.catch_warnings():  # a group without frames (a command absent from the test set) is NaN
            warnings.filterwarnings("ignore", message=".*was called before the ``update`` method.*")
            out[kind] = float(metric.compute())
            out.update({f"{kind}_{task}": float(v) for task, v in metric.compute_per_task().items()})
        metric.reset()
    return out


class GroupedControlErrors(nn.Module):
    """TaskWeightedMSE and TaskWeightedMAE of each named group of frames, updated on the frames of its index."""

    def __init__(self, groups: Sequence[str], weights: Sequence[float] = CODEVILLA_WEIGHTS) -> None:
        super().__init__()
        self.groups = tuple(groups)
        self.mse = nn.ModuleList(TaskWeightedMSE(weights) for _ in self.groups)
        self.mae = nn.ModuleList(TaskWeightedMAE(weights) for _ in self.groups)

    def update(self, preds: Tensor, target: Tensor, group: Tensor) -> None:
        """Update group k on the rows of (B, 4) preds and target whose (B,) `group` is k (-1: in no group)."""
        for k in range(len(self.groups)):
            rows = group == k
            if rows.any():
                self.mse[k].update(preds[rows], target[rows])
                self.mae[k].update(preds[rows], target[rows])

    def results(self, name: str) -> dict[str, float]:
        """`control_results` of one group (NaN where no process saw a frame of it), then reset."""
        k = self.groups.index(name)
        return control_results(self.mse[k], self.mae[k])

    def totals(self, prefix: str = "") -> dict[str, float]:
        """{mse_<name>, mae_<name>}: the task-weighted errors of the groups named `<prefix><name>`, then reset."""
        out: dict[str, float] = {}
        for group in self.groups:
            if group.startswith(prefix):
                results = self.results(group)
                out.update({f"{kind}_{group[len(prefix):]}": results[kind] for kind in ("mse", "mae")})
        return out


class FrameErrors(Metric):
    """Each frame's task-weighted absolute error `ae` and squared error `se` (float64), with integer labels per
    frame (e.g. its command), gathered over processes: rank 0's frames, then rank 1's, ..."""

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    def __init__(self, labels: Sequence[str] = (), weights: Sequence[float] = CODEVILLA_WEIGHTS, **kwargs) -> None:
        super().__init__(**kwargs)
        self.weights = tuple(float(w) for w in weights)
        if len(self.weights) != len(TASKS):
            raise ValueError(f"weights: expected 4 values for {', '.join(TASKS)}, got {len(self.weights)}")
        self.labels = tuple(labels)
        for name in ("ae", "se", *self.labels):
            self.add_state(name, default=[], dist_reduce_fx="cat")

    def update(self, preds: Tensor, target: Tensor, **labels: Tensor) -> None:
        """Add (B, 4) predictions and targets, and a (B,) integer tensor for each of the labels."""
        _check(preds, target)
        if set(labels) != set(self.labels):
            raise ValueError(f"labels: expected {sorted(self.labels)}, got {sorted(labels)}")
        diff = preds.detach() - target.detach()
        w = _weights(self.weights, diff).double()
        self.ae.append((diff.abs().double() * w).sum(dim=1))
        self.se.append((diff.square().double() * w).sum(dim=1))
        for name, values in labels.items():
            getattr(self, name).append(values.detach().long().reshape(-1))

    def compute(self) -> dict[str, Tensor]:
        """{ae, se, *labels}: (N,) per frame, in the order the frames came."""
        return {name: dim_zero_cat(getattr(self, name)) for name in ("ae", "se", *self.labels)}
