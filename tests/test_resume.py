"""A `fit` killed with SIGKILL mid-epoch and resumed with `--ckpt_path last` ends where an uninterrupted run ends."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from reliability_helpers import agent_args, cil_root, fit_and_kill, gaze_cache, read_row, saliency_args

from gazeattn.cli import main

TASKS = {
    # name: (data, arguments, log folder name, Table row file)
    "agent": (cil_root, agent_args, Path("agents") / "raw", "table2_row.csv"),
    "saliency": (gaze_cache, saliency_args, Path("demo_gaze") / "rgb_branch", "table1_row.csv"),
}


@pytest.mark.parametrize("task", sorted(TASKS))
def test_killed_fit_resumes_to_the_same_weights_and_test_metrics(tmp_path, task):
    make_data, make_args, name, row_file = TASKS[task]
    data, logs = make_data(tmp_path), tmp_path / "logs"
    runs = logs / name

    assert main(["fit", *make_args(data, logs, version="whole")]) == 0
    whole = runs / "whole" / "checkpoints" / "last.ckpt"

    # 8 steps, 4 batches per epoch: step 6 is the 2nd batch of epoch 1 (a mid-epoch kill)
    cut = make_args(data, logs, version="cut")
    fit_and_kill(cut, runs / "cut" / "checkpoints" / "epoch=1-step=6.ckpt")
    last = runs / "cut" / "checkpoints" / "last.ckpt"
    assert torch.load(last, weights_only=True)["global_step"] == 6
    assert main(["fit", *cut, "--ckpt_path", "last"]) == 0

    a, b = (torch.load(p, weights_only=True) for p in (whole, last))
    assert a["global_step"] == b["global_step"] == 8
    assert a["state_dict"].keys() == b["state_dict"].keys()
    for key, value in a["state_dict"].items():
        torch.testing.assert_close(b["state_dict"][key], value, rtol=0, atol=1e-5, msg=key)

    rows = {}
    for version, ckpt in (("whole", whole), ("cut", last)):
        assert main(["test", *make_args(data, logs, version=f"{version}_test"), "--ckpt_path", str(ckpt)]) == 0
        rows[version] = read_row(runs / f"{version}_test" / row_file)
    assert rows["whole"].keys() == rows["cut"].keys() and len(rows["whole"]) > 5
    for key, value in rows["whole"].items():
        assert rows["cut"][key] == pytest.approx(value, abs=1e-5), key
