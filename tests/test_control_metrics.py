"""Task-weighted control errors: Codevilla weights, hand-computed values, accumulation, merging, bad input, groups
of frames and per-frame errors."""

from __future__ import annotations

import math

import pytest
import torch
from torchmetrics import MetricCollection

from gazeattn.metrics import TaskWeightedMAE, TaskWeightedMSE
from gazeattn.metrics.control import (
    CODEVILLA_WEIGHTS,
    TASKS,
    FrameErrors,
    GroupedControlErrors,
    task_weighted_mae,
    task_weighted_mse,
)

ERR = torch.tensor([[1.0, 2.0, 3.0, 4.0]])  # target - pred per task


def test_codevilla_weights():
    # 0.95 * (0.5 steer + 0.45 throttle + 0.05 brake) + 0.05 speed
    assert CODEVILLA_WEIGHTS == pytest.approx((0.475, 0.4275, 0.0475, 0.05))
    assert sum(CODEVILLA_WEIGHTS) == pytest.approx(1.0)
    assert TASKS == ("steer", "throttle", "brake", "speed")


def test_functional_by_hand():
    zeros = torch.zeros(1, 4)
    assert float(task_weighted_mse(zeros, ERR)) == pytest.approx(0.475 + 0.4275 * 4 + 0.0475 * 9 + 0.05 * 16)
    assert float(task_weighted_mae(zeros, -ERR)) == pytest.approx(0.475 + 0.4275 * 2 + 0.0475 * 3 + 0.05 * 4)
    assert task_weighted_mse(zeros, ERR, per_task=True).tolist() == [1.0, 4.0, 9.0, 16.0]
    assert float(task_weighted_mse(zeros, ERR, weights=(1, 0, 0, 1))) == pytest.approx(17.0)
    # the mean is over the batch, per task
    two = torch.cat([ERR, torch.zeros(1, 4)])
    assert task_weighted_mae(torch.zeros(2, 4), two, per_task=True).tolist() == [0.5, 1.0, 1.5, 2.0]


def test_functional_is_a_differentiable_loss():
    pred = torch.zeros(3, 4, requires_grad=True)
    task_weighted_mse(pred, torch.ones(3, 4)).backward()
    # d/dp of w_k mean_b (p - 1)^2 = -2 w_k / B
    want = -2 * torch.tensor(CODEVILLA_WEIGHTS) / 3
    assert torch.allclose(pred.grad, want.expand(3, 4))


def test_metrics_accumulate_over_batches_and_give_per_task_values():
    gen = torch.Generator().manual_seed(0)
    pred, target = torch.rand(10, 4, generator=gen), torch.rand(10, 4, generator=gen)
    metrics = MetricCollection({"mse": TaskWeightedMSE(), "mae": TaskWeightedMAE()})
    metrics.update(pred[:3], target[:3])
    metrics.update(pred[3:], target[3:])
    got = metrics.compute()
    assert float(got["mse"]) == pytest.approx(float(task_weighted_mse(pred, target)), rel=1e-6)
    assert float(got["mae"]) == pytest.approx(float(task_weighted_mae(pred, target)), rel=1e-6)
    per = metrics["mse"].compute_per_task()
    want = ((pred - target) ** 2).mean(0)
    assert list(per) == list(TASKS)
    assert [float(v) for v in per.values()] == pytest.approx(want.tolist(), rel=1e-6)


def test_two_merged_instances_equal_one_over_all_data():
    gen = torch.Generator().manual_seed(1)
    pred, target = torch.rand(9, 4, generator=gen), torch.rand(9, 4, generator=gen)
    for cls in (TaskWeightedMSE, TaskWeightedMAE):
        one, a, b = cls(weights=(0.1, 0.2, 0.3, 0.4)), cls(weights=(0.1, 0.2, 0.3, 0.4)), cls(weights=(0.1, 0.2, 0.3, 0.4))
        one.update(pred, target)
        a.update(pred[:5], target[:5])
        b.update(pred[5:], target[5:])
        a.merge_state(b)
        assert float(a.compute()) == pytest.approx(float(one.compute()), rel=1e-6)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: task_weighted_mse(torch.zeros(2, 3), torch.zeros(2, 3)), "preds"),
        (lambda: task_weighted_mae(torch.zeros(2, 4), torch.zeros(3, 4)), "target"),
        (lambda: task_weighted_mse(torch.zeros(2, 4), torch.zeros(2, 4), weights=(1, 2)), "weights"),
        (lambda: TaskWeightedMSE(weights=(1, 2, 3)), "weights"),
        (lambda: TaskWeightedMAE().update(torch.zeros(4), torch.zeros(4)), "preds"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_per_task_values_are_synced_like_compute():
    # a fake second process: its states are gathered next to this one's and summed
    gen = torch.Generator().manual_seed(2)
    pred, target = torch.rand(8, 4, generator=gen), torch.rand(8, 4, generator=gen)
    other = TaskWeightedMSE()
    other.update(pred[5:], target[5:])
    others = {(t.dtype, tuple(t.shape)): t for t in (other.se_sum, other.se_count)}

    def gather(tensor, group=None):
        return [tensor, others[(tensor.dtype, tuple(tensor.shape))]]

    rank = TaskWeightedMSE(dist_sync_fn=gather, distributed_available_fn=lambda: True)
    rank.update(pred[:5], target[:5])
    per = rank.compute_per_task()
    want = ((pred - target) ** 2).mean(0)
    assert [float(v) for v in per.values()] == pytest.approx(want.tolist(), rel=1e-6)
    assert float(rank.compute()) == pytest.approx(float(task_weighted_mse(pred, target)), rel=1e-6)
    assert int(rank.se_count) == 5  # the local state is restored after the sync


W = (0.5, 0.25, 0.125, 0.125)
# target - pred of 5 frames and their commands (follow, follow, left, straight, none); with the weights W each
# frame's task-weighted absolute error is 0.5, 1.0, 0.5, 0.25, 1.0 and its squared error 0.5, 4.0, 2.0, 0.5, 2.0
FRAMES = torch.tensor([[1.0, 0, 0, 0], [0, 4, 0, 0], [0, 0, 4, 0], [0, 0, 0, -2], [2, 0, 0, 0]])
COMMAND = torch.tensor([0, 0, 1, 3, 4])


def test_grouped_errors_by_hand_with_an_absent_group_nan():
    errors = GroupedControlErrors(("follow", "left", "right", "straight"), W)
    zeros = torch.zeros(5, 4)
    errors.update(zeros[:3], FRAMES[:3], COMMAND[:3])  # two batches; the none frame (4) is in no group
    errors.update(zeros[3:], FRAMES[3:], COMMAND[3:])
    got = errors.totals()
    assert list(got) == [f"{k}_{c}" for c in ("follow", "left", "right", "straight") for k in ("mse", "mae")]
    assert got["mae_follow"] == pytest.approx(0.75) and got["mse_follow"] == pytest.approx(2.25)  # (0.5 + 4) / 2
    assert got["mae_left"] == pytest.approx(0.5) and got["mse_left"] == pytest.approx(2.0)
    assert got["mae_straight"] == pytest.approx(0.25) and got["mse_straight"] == pytest.approx(0.5)
    assert math.isnan(got["mae_right"]) and math.isnan(got["mse_right"])  # no right frame: NaN, not 0
    assert all(math.isnan(v) for v in errors.totals().values())  # totals reset the metrics
    errors.update(zeros, FRAMES, COMMAND)
    assert errors.results("left")["mse_brake"] == pytest.approx(16.0)  # the per-task errors of one group
    towns = GroupedControlErrors(("A/follow", "A/left", "AB/follow"), W)
    towns.update(zeros, FRAMES, torch.tensor([0, 2, 1, -1, -1]))
    assert towns.totals("A/") == pytest.approx({"mse_follow": 0.5, "mae_follow": 0.5, "mse_left": 2.0, "mae_left": 0.5})


def test_frame_errors_by_hand_average_to_the_metrics():
    frames = FrameErrors(("command",), W)
    frames.update(torch.zeros(3, 4), FRAMES[:3], command=COMMAND[:3])
    frames.update(torch.zeros(2, 4), FRAMES[3:], command=COMMAND[3:])
    got = frames.compute()
    assert got["ae"].tolist() == [0.5, 1.0, 0.5, 0.25, 1.0] and got["se"].tolist() == [0.5, 4.0, 2.0, 0.5, 2.0]
    assert got["command"].tolist() == COMMAND.tolist() and got["ae"].dtype == torch.float64
    gen = torch.Generator().manual_seed(3)
    pred, target = torch.rand(7, 4, generator=gen), torch.rand(7, 4, generator=gen)
    frames = FrameErrors()
    frames.update(pred, target)
    got = frames.compute()
    assert float(got["ae"].mean()) == pytest.approx(float(task_weighted_mae(pred, target)), rel=1e-6)
    assert float(got["se"].mean()) == pytest.approx(float(task_weighted_mse(pred, target)), rel=1e-6)
    with pytest.raises(ValueError, match="labels"):
        FrameErrors(("command",)).update(pred, target, town=COMMAND)
