"""AgentTask: the loss of the command's head, the lr decay, fit + test through the CLI, Table II rows (per town and
per command), the test frames' errors, and the table."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from config_helpers import fit_configs
from driving_helpers import write_attention, write_cil_root
from lightning.pytorch import Trainer
from torch import nn
from torch.utils.data import DataLoader

from gazeattn.cli import main
from gazeattn.data.cil_hdf5 import index_split
from gazeattn.errors import DataError
from gazeattn.metrics.control import CODEVILLA_WEIGHTS
from gazeattn.reports.table2 import summarise, table2
from gazeattn.runs import (
    TABLE2_COMMANDS,
    TABLE2_METRICS,
    TABLE2_ROW,
    read_table2_rows,
    read_test_frames,
    run_precision,
    write_curve_point,
)
from gazeattn.runs import write_table2_row as write_row
from gazeattn.tasks.agent import AgentTask


class Fixed(nn.Module):
    """Predicts a learnable constant per command (for hand-computable losses)."""

    def __init__(self) -> None:
        super().__init__()
        self.table = nn.Parameter(torch.arange(20, dtype=torch.float32).reshape(5, 4) / 10)

    def forward(self, batch):
        return self.table[batch["command"]]


class Given(nn.Module):
    """Predicts what the batch says (`preds`), for hand-computed test errors."""

    def forward(self, batch):
        return batch["preds"]


def test_test_rows_per_command_and_the_frames_by_hand(tmp_path):
    """Frames of known commands and errors: the row's per-command errors by hand (right: no frame, an empty cell),
    and the frames' file, in the loader's order, averaging to the row's task-weighted MAE and MSE."""
    w = (0.5, 0.25, 0.125, 0.125)
    # target - pred per frame: task-weighted |e| 0.5, 1.0, 0.5, 0.25, 1.0; e^2 0.5, 4.0, 2.0, 0.5, 2.0
    errors = torch.tensor([[1.0, 0, 0, 0], [0, 4, 0, 0], [0, 0, 4, 0], [0, 0, 0, -2], [2, 0, 0, 0]])
    command = torch.tensor([0, 0, 1, 3, 4])  # follow, follow, left, straight, none
    batches = [{"preds": torch.zeros(n, 4), "target": errors[sl], "command": command[sl]}
               for n, sl in ((3, slice(0, 3)), (2, slice(3, 5)))]
    trainer = Trainer(logger=False, default_root_dir=tmp_path, accelerator="cpu", devices=1,
                      enable_progress_bar=False, enable_model_summary=False)
    trainer.test(AgentTask(Given(), weights=w), dataloaders=DataLoader(batches, batch_size=None))
    (row,) = _read(tmp_path / TABLE2_ROW)
    assert float(row["mae"]) == pytest.approx(3.25 / 5) and float(row["mse"]) == pytest.approx(9.0 / 5)
    assert float(row["mae_follow"]) == pytest.approx(0.75) and float(row["mse_follow"]) == pytest.approx(2.25)
    assert float(row["mae_left"]) == pytest.approx(0.5) and float(row["mse_straight"]) == pytest.approx(0.5)
    assert row["mae_right"] == row["mse_right"] == ""  # no right frame: empty, not 0
    frames = read_test_frames(tmp_path)
    assert frames["ae"].tolist() == [0.5, 1.0, 0.5, 0.25, 1.0] and frames["se"].tolist() == [0.5, 4.0, 2.0, 0.5, 2.0]
    assert frames["command"].tolist() == [0, 0, 1, 3, 4] and frames["town"].tolist() == [-1] * 5
    assert frames["towns"].shape == (0,)
    assert frames["ae"].mean() == pytest.approx(float(row["mae"]), rel=1e-6)
    assert frames["se"].mean() == pytest.approx(float(row["mse"]), rel=1e-6)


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
        "--data.init_args.val_files", "0",  # validate on SeqVal, the paper's way: the curve's last point is the test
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
    run = logs / "demo" / "agents" / agent / "seed7"  # the run's own folder: its config's, with its seed
    curve = _read(run / "val_curve.csv")
    assert [r["step"] for r in curve] == ["3", "6"]
    assert all(float(r["mse"]) > 0 and float(r["mae"]) > 0 for r in curve)
    w = CODEVILLA_WEIGHTS
    for r in curve:  # the logged total is the weighted sum of the logged per-task errors
        total = sum(wk * float(r[f"mae_{t}"]) for wk, t in zip(w, ("steer", "throttle", "brake", "speed"), strict=True))
        assert float(r["mae"]) == pytest.approx(total, rel=1e-5)
    ckpt = run / "checkpoints" / "last.ckpt"
    assert torch.load(ckpt, weights_only=True)["global_step"] == 6  # no pickled code in the checkpoint
    assert run_precision(run) in ("bf16-mixed", "32-true")  # what the report states, from its config.yaml

    assert main(["test", *args, "--trainer.logger.init_args.version", "elsewhere", "--ckpt_path", str(ckpt)]) == 0
    (row,) = _read(run / "table2_row.csv")  # into the run it tests, whatever the logger's folder
    assert not (logs / "demo" / "elsewhere" / "table2_row.csv").exists()
    assert row["agent"] == agent and row["seed"] == "7" and row["step"] == "6"
    assert float(row["mse"]) == pytest.approx(float(curve[-1]["mse"]), rel=1e-5)  # val = the test split


def test_the_row_records_the_training_frames_the_fit_sampled(tmp_path, capsys):
    """`--data.init_args.train_files 1`: the fit samples the first file's 12 frames; its checkpoints keep the count
    and `gazeattn test` writes it into the row (train_frames), read back as a number; more files than SeqTrain
    holds: exit 2 and one line naming the split folder."""
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=1, rows=12)
    logs = tmp_path / "logs"
    args = [*_cli_args("raw", root, logs), "--data.init_args.train_files", "1"]
    assert main(["fit", *args]) == 0
    run = logs / "demo" / "agents" / "raw" / "seed1"
    ckpt = run / "checkpoints" / "last.ckpt"
    assert torch.load(ckpt, weights_only=True)["train_frames"] == 12
    assert main(["test", *args, "--ckpt_path", str(ckpt)]) == 0
    (row,) = _read(run / TABLE2_ROW)
    assert row["train_frames"] == "12" and list(row)[:5] == ["agent", "seed", "step", "train_frames", "town"]
    assert read_table2_rows(run / TABLE2_ROW)[0]["train_frames"] == 12.0
    capsys.readouterr()
    assert main(["fit", *args[:-1], "3", "--trainer.logger.init_args.version", "files3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (f"gazeattn: error: {root / 'SeqTrain'}: train_files: the first 3 files asked for, but the "
                       "split holds only 2 data_*.h5 files")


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
        curves[convert_on] = _read(logs / "demo" / "agents" / "dual" / "seed7" / "val_curve.csv")
    assert len(curves["device"]) == 2 and curves["device"] == curves["loader"]


def test_test_rows_per_town_add_up_to_the_whole_split(tmp_path):
    """With towns on the test files, `gazeattn test` writes the whole split's row and one per town; the
    per-town errors, weighted by their frames, give the whole split's (a mean over rows); Table II lists them."""
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=3, rows=12, val_towns=["Town01", "Town02", "Town02"])
    logs = tmp_path / "logs"
    args = _cli_args("raw", root, logs)
    assert main(["fit", *args, "--seed_everything", "7"]) == 0
    run = logs / "demo" / "agents" / "raw" / "seed7"
    assert main(["test", *args, "--ckpt_path", str(run / "checkpoints" / "last.ckpt")]) == 0
    rows = {r["town"]: r for r in _read(run / "table2_row.csv")}
    assert list(rows) == ["all", "Town01", "Town02"]
    for key in ("mse", "mae", "mae_steer"):  # Town01 holds 12 test frames, Town02 24
        whole = (12 * float(rows["Town01"][key]) + 24 * float(rows["Town02"][key])) / 36
        assert float(rows["all"][key]) == pytest.approx(whole, rel=1e-5)
    frames = read_test_frames(run)  # in the split's order: each row's errors, per command, are its frames' means
    test = index_split(root / "SeqVal")
    assert frames["command"].tolist() == test.command.tolist() and list(frames["towns"]) == ["Town01", "Town02"]
    assert frames["town"].tolist() == [0] * 12 + [1] * 24
    for town, row in rows.items():
        mine = np.ones(36, bool) if town == "all" else frames["town"] == ["Town01", "Town02"].index(town)
        assert frames["ae"][mine].mean() == pytest.approx(float(row["mae"]), rel=1e-6)
        assert frames["se"][mine].mean() == pytest.approx(float(row["mse"]), rel=1e-6)
        for c, command in enumerate(TABLE2_COMMANDS):
            of = mine & (frames["command"] == c)
            for kind, key in (("mae", "ae"), ("mse", "se")):
                cell = row[f"{kind}_{command}"]
                assert (cell == "") if not of.any() else float(cell) == pytest.approx(frames[key][of].mean(), rel=1e-6)
    text = table2([logs], out=tmp_path / "t2.md", cil_root=root)
    assert "| blind_mean | 1 |" in text and "MAE / blind" in text and "Per town" in text
    assert f"{float(rows['Town02']['mae']):.4f} ± 0.0000" in text.split("Per town")[1]


def test_table2_reads_old_rows_without_per_command_columns(tmp_path):
    """A row of a run tested before the per-command columns: its agent's per-command cells are n/a, the rest as
    before; a new run's per-command MAE is listed (mean ± std over seeds) after the per-task one."""
    old = tmp_path / "old" / TABLE2_ROW
    old.parent.mkdir()
    tasks = ("steer", "throttle", "brake", "speed")
    header = ["agent", "seed", "step", "town", "mse", "mae", *(f"{k}_{t}" for k in ("mse", "mae") for t in tasks)]
    old.write_text(",".join(header) + "\nraw,1,10,all,0.02,0.04," + ",".join(["0.01"] * 8) + "\n")
    for seed, mae_left in ((1, 0.1), (2, 0.3)):
        write_row(tmp_path / f"new{seed}", {"agent": "dual", "seed": seed, "step": 10, "mse": 0.01, "mae": 0.02,
                                            "mae_left": mae_left, "mae_right": math.nan})
    text = table2([tmp_path], out=tmp_path / "t2.md")
    head, _, raw, dual = text.splitlines()[:4]
    assert head.endswith("| MAE speed | MAE follow | MAE left | MAE right | MAE straight |")
    assert head.startswith("| Agent | seeds | Multi-Task MSE (↓) | Multi-Task MAE (↓) | MSE vs raw | MAE vs raw | "
                           "P(MAE < raw) | MAE verdict |")
    assert raw == ("| raw | 1 | 0.0200 ± 0.0000 | 0.0400 ± 0.0000 | — | — | — | — | "
                   + " | ".join(["0.0100 ± 0.0000"] * 4) + " | n/a | n/a | n/a | n/a |")
    # one seed of raw against two of dual: the change, but no interval and no verdict
    assert dual.startswith("| dual | 2 | 0.0100 ± 0.0000 | 0.0200 ± 0.0000 | -50.0% (no interval: 1 seed of raw) | "
                           "-50.0% (no interval: 1 seed of raw) | n/a | below raw: n/a |")
    assert dual.endswith("| 0.2000 ± 0.1414 | n/a | n/a |")  # left: (0.1, 0.3); right: NaN; straight: none
    table = {r["agent"]: r for r in _read(tmp_path / "t2.csv")}
    assert float(table["dual"]["mae_left_mean"]) == pytest.approx(0.2) and table["raw"]["mae_left_mean"] == "nan"
    (old_row,) = read_table2_rows(old)  # nor a train_frames column (rows before the study's sizes): NaN
    assert math.isnan(old_row["train_frames"]) and math.isnan(read_table2_rows(tmp_path / "new1" / TABLE2_ROW)[0][
        "train_frames"])  # a row written without it: an empty cell


def test_table2_summaries_do_not_depend_on_the_order_runs_finished():
    """Runs side by side finish in any order: the seeds' mean and std are the same floats, to the last bit."""
    rows = [{"agent": "raw", "seed": s, "town": "all", **{m: v * k for k, m in enumerate(("mse", "mae"), 1)}}
            for s, v in ((1, 0.06369616873214544), (2, 0.026978671376387032), (3, 0.004097352393619469))]
    for k in TABLE2_METRICS[2:]:  # the per-task and per-command errors
        for r in rows:
            r[k] = 0.0
    assert summarise(rows) == summarise([rows[0], rows[2], rows[1]]) == summarise([rows[2], rows[0], rows[1]])
