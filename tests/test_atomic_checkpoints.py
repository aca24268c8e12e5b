"""Checkpoints are written whole or not at all (gazeattn.checkpoints.AtomicCheckpointIO, used by every trainer
of the `gazeattn` command), and a killed write's temporary is one the pipeline's sweep recognises."""

from __future__ import annotations

import os

import pytest
import torch
from reliability_helpers import agent_args, cil_root

from gazeattn.checkpoints import AtomicCheckpointIO
from gazeattn.cli import lightning_main
from gazeattn.io import TEMPORARY


def test_a_checkpoint_is_renamed_into_place_and_a_failed_write_leaves_nothing(tmp_path, monkeypatch):
    path = tmp_path / "checkpoints" / "last.ckpt"
    io = AtomicCheckpointIO()
    io.save_checkpoint({"global_step": 3, "w": torch.arange(4.0)}, path)
    assert torch.load(path, weights_only=True)["global_step"] == 3
    names = []

    def failing_save(obj, f):
        names.append(os.path.basename(f))
        open(f, "wb").write(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", failing_save)
    with pytest.raises(OSError):
        io.save_checkpoint({"global_step": 4}, path)
    assert TEMPORARY.match(names[0]).group(1) == str(os.getpid())  # the sweep's pattern, with the writer's pid
    assert sorted(p.name for p in path.parent.iterdir()) == ["last.ckpt"]  # the old one, whole
    assert torch.load(path, weights_only=True)["global_step"] == 3


def test_the_command_trainers_write_through_it(tmp_path):
    cli = lightning_main(agent_args(cil_root(tmp_path), tmp_path / "logs", version="v"), run=False)
    assert type(cli.trainer.strategy.checkpoint_io) is AtomicCheckpointIO
