"""AgentTask: the loss of the command's head, the lr decay, fit + test through the CLI, Table II rows and table."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch
from config_helpers import fit_configs
from driving_helpers import write_attention, write_cil_root
from torch import nn

from gazeattn.cli import main
from gazeattn.errors import DataError
from gazeattn.metrics.control import CODEVILLA_WEIGHTS
from gazeattn.reports.table2 import summarise, table2
from gazeattn.runs import write_curve_point
from gazeattn.runs import write_table2_row as write_row
from gazeattn.tasks.agent import AgentTask


class Fixed(nn.Module):
    """Predicts a learnable constant per command (for hand-computable losses)."""

    def __init__(self) -> None:
        super().__init__()
        self.table = nn.Parameter(torch.arange(20, dtype=torch.float32).reshape(5, 4) / 10)

    def forward(self, batch):
        return self.table[batch["command"]]


def test_loss_is_the_task_weighted_mse_of_the_command_head():
    task = AgentTask(Fixed())
    batch = {"command": torch.tensor([0, 3]), "target": torch.zeros(2, 4)}
    loss = task.training_step(batch, 0)
    preds = torch.tensor([[0.0, 0.1, 0.2, 0.3], [1.2, 1.3, 1.4, 1.5]])
    expected = sum(w * preds[:, k].square().mean() for k, w in enumerate(CODEVILLA_WEIGHTS))
    torch.testing.assert_close(loss, expected)


def test_step_decay_halves_the_lr():
    task = AgentTask(Fixed(), lr=1e-3, lr_step=2)
    conf = task.configure_optimizers()
    opt, sched = conf["optimizer"], conf["lr_scheduler"]["scheduler"]
    lrs = []
    for _ in range(5):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert lrs == pytest.approx([1e-3, 1e-3, 5e-4, 5e-4, 2.5e-4])
    assert conf["lr_scheduler"]["interval"] == "step"
    assert isinstance(AgentTask(Fixed()).configure_optimizers(), torch.optim.Adam)


def test_curve_points_replace_those_of_a_resumed_run(tmp_path):
    path = tmp_path / "val_curve.csv"
    for step, mae in ((50, 0.5), (100, 0.4), (150, 0.3), (100, 0.35), (150, 0.25)):  # resumed from step 50
        write_curve_point(path, step, {"mse": 1.0, "mae": mae})
    assert [(r["step"], r["mae"]) for r in _read(path)] == [("50", "0.5"), ("100", "0.35"), ("150", "0.25")]


def _cli_args(agent: str, root: Path, logs: Path) -> list[str]:
    return [
        *fit_configs(f"agents/{agent}/seed1"),
        "--data.init_args.root", str(root),
        "--data.init_args.batch_size", "8",
        "--data.init_args.num_workers", "0",
        "--model.init_args.model.init_args.width", "0.0625",
        "--trainer.max_steps", "6",
        "--trainer.val_check_interval", "3",
        "--trainer.log_every_n_steps", "1",
        "--trainer.logger.init_args.save_dir", str(logs),
        "--trainer.callbacks.init_args.every_n_train_steps", "3",
        "--trainer.enable_progress_bar", "false",
        "--trainer.enable_model_summary", "false",
    ]


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("agent", ["raw", "dual"])
def test_fit_then_test_writes_curve_and_table2_row(tmp_path, agent):
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=1, rows=12)
    if agent == "dual":
        write_attention(root, "SeqTrain")
        write_attention(root, "SeqVal")
    logs = tmp_path / "logs"
    args = _cli_args(agent, root, logs)
    assert main(["fit", *args, "--seed_everything", "7"]) == 0
    run = logs / "demo" / "agents" / agent / "seed1"  # the run's own folder, named by its config
    curve = _read(run / "val_curve.csv")
    assert [r["step"] for r in curve] == ["3", "6"]
    assert all(float(r["mse"]) > 0 and float(r["mae"]) > 0 for r in curve)
    w = CODEVILLA_WEIGHTS
    for r in curve:  # the logged total is the weighted sum of the logged per-task errors
        total = sum(wk * float(r[f"mae_{t}"]) for wk, t in zip(w, ("steer", "throttle", "brake", "speed"), strict=True))
        assert float(r["mae"]) == pytest.approx(total, rel=1e-5)
    ckpt = run / "checkpoints" / "last.ckpt"
    assert torch.load(ckpt, weights_only=True)["global_step"] == 6  # no pickled code in the checkpoint

    assert main(["test", *args, "--trainer.logger.init_args.version", "elsewhere", "--ckpt_path", str(ckpt)]) == 0
    (row,) = _read(run / "table2_row.csv")  # into the run it tests, whatever the logger's folder
    assert not (logs / "demo" / "elsewhere" / "table2_row.csv").exists()
    assert row["agent"] == agent and row["seed"] == "7" and row["step"] == "6"
    assert float(row["mse"]) == pytest.approx(float(curve[-1]["mse"]), rel=1e-5)  # val = the test split


def test_table2_mean_and_std_over_seeds(tmp_path):
    rows = [("raw", 1, 0.02, 0.04), ("raw", 2, 0.04, 0.02), ("dual", 1, 0.01, 0.01), ("dual", 2, 0.01, 0.03)]
    for k, (agent, seed, mse, mae) in enumerate(rows):
        write_row(tmp_path / f"run{k}", {"agent": agent, "seed": seed, "step": 10, "mse": mse, "mae": mae})
    write_row(tmp_path / "run9", {"agent": "raw", "seed": 2, "step": 10, "mse": 0.04, "mae": 0.02})  # duplicate
    text = table2([tmp_path], out=tmp_path / "t2.md")
    table = {r["agent"]: r for r in _read(tmp_path / "t2.csv")}
    assert list(table) == ["raw", "dual"]  # the paper's order
    assert int(table["raw"]["seeds"]) == 2
    assert float(table["raw"]["mse_mean"]) == pytest.approx(0.03)
    assert float(table["raw"]["mse_std"]) == pytest.approx(0.0141421356, rel=1e-6)  # sample std of (0.02, 0.04)
    assert float(table["dual"]["mae_mean"]) == pytest.approx(0.02)
    assert "-33.3%" in text and "-33.3%" in (tmp_path / "t2.md").read_text()  # dual MSE 0.01 vs raw 0.03
    assert summarise([{"agent": "soft", "seed": 1, **{m: 1.0 for m in ("mse", "mae")}, "step": 1,
                       **{f"{k}_{t}": 0.0 for k in ("mse", "mae")
                          for t in ("steer", "throttle", "brake", "speed")}}])[0]["mse_std"] == 0.0
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no table2_row.csv inside"):
        table2([tmp_path / "empty"])


def test_converting_on_the_device_trains_as_converting_in_the_loader(tmp_path):
    """`convert_on: device` (uint8 batches, float and masks in on_after_batch_transfer, called by the Trainer)
    trains the dual agent exactly as `loader` (the loader's float batches): the same validation curve."""
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=1, rows=12)
    write_attention(root, "SeqTrain")
    write_attention(root, "SeqVal")
    curves = {}
    for convert_on in ("loader", "device"):
        logs = tmp_path / convert_on
        args = [*_cli_args("dual", root, logs), "--data.init_args.convert_on", convert_on]
        assert main(["fit", *args, "--seed_everything", "7"]) == 0
        curves[convert_on] = _read(logs / "demo" / "agents" / "dual" / "seed1" / "val_curve.csv")
    assert len(curves["device"]) == 2 and curves["device"] == curves["loader"]


def test_test_rows_per_town_add_up_to_the_whole_split(tmp_path):
    """With towns on the test files, `gazeattn test` writes the whole split's row and one per town; the
    per-town errors, weighted by their frames, give the whole split's (a mean over rows); Table II lists them."""
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=3, rows=12, val_towns=["Town01", "Town02", "Town02"])
    logs = tmp_path / "logs"
    args = _cli_args("raw", root, logs)
    assert main(["fit", *args, "--seed_everything", "7"]) == 0
    run = logs / "demo" / "agents" / "raw" / "seed1"
    assert main(["test", *args, "--ckpt_path", str(run / "checkpoints" / "last.ckpt")]) == 0
    rows = {r["town"]: r for r in _read(run / "table2_row.csv")}
    assert list(rows) == ["all", "Town01", "Town02"]
    for key in ("mse", "mae", "mae_steer"):  # Town01 holds 12 test frames, Town02 24
        whole = (12 * float(rows["Town01"][key]) + 24 * float(rows["Town02"][key])) / 36
        assert float(rows["all"][key]) == pytest.approx(whole, rel=1e-5)
    text = table2([logs], out=tmp_path / "t2.md", cil_root=root)
    assert "| blind_mean | 1 |" in text and "MAE / blind" in text and "Per town" in text
    assert f"{float(rows['Town02']['mae']):.4f} ± 0.0000" in text.split("Per town")[1]


def test_table2_summaries_do_not_depend_on_the_order_runs_finished():
    """Runs side by side finish in any order: the seeds' mean and std are the same floats, to the last bit."""
    rows = [{"agent": "raw", "seed": s, "town": "all", **{m: v * k for k, m in enumerate(("mse", "mae"), 1)}}
            for s, v in ((1, 0.06369616873214544), (2, 0.026978671376387032), (3, 0.004097352393619469))]
    for k in ("mse_steer", "mse_throttle", "mse_brake", "mse_speed", "mae_steer", "mae_throttle", "mae_brake", "mae_speed"):
        for r in rows:
            r[k] = 0.0
    assert summarise(rows) == summarise([rows[0], rows[2], rows[1]]) == summarise([rows[2], rows[0], rows[1]])
