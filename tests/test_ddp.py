"""DDP on the CPU (2 processes, gloo): fit and test of both tasks, and predict, agree with one process.

How the data is split: Lightning wraps the training EpochSampler in a DistributedSampler without a shuffle of
its own, so rank r takes positions r, r + 2, ... of the epoch's order; a DDP batch of B per rank is the
single-process batch of 2B of the same epoch. Sizes here are multiples of 2B, so no rank pads its share.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from reliability_helpers import agent_args, cil_root, gaze_cache, read_row, run_cli, saliency_args
from test_attention_writer import _args as predict_args
from test_attention_writer import predict_inputs

from gazeattn.cli import main
from gazeattn.runs import read_test_frames


def _batch(args: list[str], size: int) -> list[str]:
    return [*args, "--data.init_args.batch_size", str(size)]


def test_saliency_fit_and_test_under_ddp_equal_one_process(tmp_path):
    cache, logs = gaze_cache(tmp_path), tmp_path / "logs"
    runs = logs / "demo"
    assert main(["fit", *_batch(saliency_args(cache, logs, steps=4, version="one"), 4)]) == 0
    run_cli("fit", _batch(saliency_args(cache, logs, steps=4, version="ddp"), 2), processes=2)
    ckpts = {v: runs / v / "checkpoints" / "last.ckpt" for v in ("one", "ddp")}
    one, ddp = (torch.load(ckpts[v], weights_only=True) for v in ("one", "ddp"))
    assert one["global_step"] == ddp["global_step"] == 4
    # Adam's first steps move every weight by ~lr * sign(gradient): where a gradient is ~0 the rounding of the
    # all-reduce flips that sign, so the weights are compared loosely and the test metrics closely
    lr = one["optimizer_states"][0]["param_groups"][0]["lr"]
    for key, value in one["state_dict"].items():
        torch.testing.assert_close(ddp["state_dict"][key], value, rtol=0, atol=2 * 4 * lr + 1e-6, msg=key)

    rows = {}
    for version, ckpt, processes in (("one", "one", 1), ("ddp", "ddp", 1), ("one_ddp", "one", 2)):
        args = [*saliency_args(cache, logs, version=f"{version}_test"), "--ckpt_path", str(ckpts[ckpt])]
        if processes == 1:
            assert main(["test", *args]) == 0
        else:
            run_cli("test", args, processes=processes, timeout=120)
        rows[version] = read_row(runs / ckpt / "table1_row.csv")  # written into the run it tests, read at once
    assert rows["one"]["frames"] == rows["one_ddp"]["frames"] == 8 and len(rows["one"]) > 10  # 4 per rank
    for key, value in rows["one"].items():
        assert rows["one_ddp"][key] == pytest.approx(value, rel=1e-5, abs=1e-6), key  # the same model
        assert rows["ddp"][key] == pytest.approx(value, rel=5e-2, abs=1e-3), key  # trained under DDP


def test_agent_fit_and_test_under_ddp(tmp_path):
    cil, logs = cil_root(tmp_path), tmp_path / "logs"
    runs = logs / "demo"
    run_cli("fit", _batch(agent_args(cil, logs, steps=4, version="ddp"), 4), processes=2)
    ddp = torch.load(runs / "ddp" / "checkpoints" / "last.ckpt", weights_only=True)
    assert ddp["global_step"] == 4  # batch norm and dropout act per rank: weights are not those of one process

    ckpt = str(runs / "ddp" / "checkpoints" / "last.ckpt")
    assert main(["test", *agent_args(cil, logs, version="one_test"), "--ckpt_path", ckpt]) == 0
    a = read_row(runs / "ddp" / "table2_row.csv")  # written into the run it tests
    frames_a = read_test_frames(runs / "ddp")
    run_cli("test", [*agent_args(cil, logs, version="ddp_test"), "--ckpt_path", ckpt], processes=2)
    b = read_row(runs / "ddp" / "table2_row.csv")
    assert len(a) > 5 and a["step"] == b["step"] == 4
    for key, value in a.items():
        assert b[key] == pytest.approx(value, rel=1e-5, abs=1e-7), key
    frames_b = read_test_frames(runs / "ddp")  # both ranks' frames, put back in the loader's order
    assert len(frames_a["ae"]) == 12 and frames_b["command"].tolist() == frames_a["command"].tolist()
    for key in ("ae", "se"):
        np.testing.assert_allclose(frames_b[key], frames_a[key], rtol=1e-5, atol=1e-7, err_msg=key)


def test_predict_under_ddp_writes_the_maps_of_one_process(tmp_path):
    root, cache, ckpt = predict_inputs(tmp_path, train_files=2)
    one, two = tmp_path / "one", tmp_path / "two"
    assert main(predict_args(root, cache, ckpt, f"--data.init_args.attention_root={one}")) == 0
    run_cli("predict", predict_args(root, cache, ckpt, f"--data.init_args.attention_root={two}")[1:], processes=2)
    files = sorted(p.relative_to(one) for p in one.rglob("*.h5"))
    assert len(files) == 4 and files == sorted(p.relative_to(two) for p in two.rglob("*.h5"))
    for name in files:
        with h5py.File(one / name, "r") as a, h5py.File(two / name, "r") as b:
            key = "mean_map" if name == Path("mean_map.h5") else "attention"
            assert (a[key][()] == b[key][()]).all(), name
