"""Two fits with the same seed give identical test metrics (agent and saliency); another seed does not."""

from __future__ import annotations

from pathlib import Path

import pytest
from reliability_helpers import agent_args, cil_root, gaze_cache, read_row, saliency_args

from gazeattn.cli import main

TASKS = {
    "agent": (cil_root, agent_args, Path("demo"), "table2_row.csv", ["--data.init_args.augment", "true"]),
    "saliency": (gaze_cache, saliency_args, Path("demo"), "table1_row.csv", []),
}


@pytest.mark.parametrize("task", sorted(TASKS))
def test_same_seed_same_test_metrics(tmp_path, task):
    make_data, make_args, name, row_file, extra = TASKS[task]
    data, logs = make_data(tmp_path), tmp_path / "logs"
    rows = {}
    for version, seed in (("a", 11), ("b", 11), ("c", 12)):
        args = [*make_args(data, logs, steps=2, version=version), *extra, "--seed_everything", str(seed)]
        assert main(["fit", *args]) == 0
        ckpt = logs / name / version / "checkpoints" / "last.ckpt"
        assert main(["test", *args, "--trainer.logger.init_args.version", f"{version}_test",
                     "--ckpt_path", str(ckpt)]) == 0  # fmt: skip
        rows[version] = read_row(logs / name / version / row_file)  # written into the run it tests
        rows[version].pop("seed", None)
    assert len(rows["a"]) > 5
    assert rows["a"] == rows["b"]  # bit for bit, not within a tolerance
    assert rows["c"]["mse" if task == "agent" else "kld"] != rows["a"]["mse" if task == "agent" else "kld"]
