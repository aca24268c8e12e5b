"""DR(eye)VE's commands, derived from its per-frame speed and course: a hand-made drive with a left and a right
turn, read as the data set ships it, prepared into a cache and trained on by the intention-branched model."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gaze_data_helpers import write_dreyeve
from lightning.pytorch import Trainer

from gazeattn.cli import main
from gazeattn.data.cache import read_index
from gazeattn.data.commands_from_motion import commands_from_speed_course
from gazeattn.data.dreyeve import FPS, open_sequence
from gazeattn.data.gaze_datamodule import GazeDataModule
from gazeattn.data.prepare import prepare
from gazeattn.errors import DataError
from gazeattn.models.dreyeve import IntentionBranched
from gazeattn.tasks.saliency import SaliencyTask
from gazeattn.vocab import COMMAND_INDEX, COMMANDS

FOLLOW, LEFT, RIGHT, STRAIGHT = (COMMAND_INDEX[c] for c in ("follow", "left", "right", "straight"))
# 90 km/h at 25 fps: 1 m a frame. 20 m north, a 90-degree left turn over 16 m (radius 10 m), 25 m west, a right
# turn back north over 16 m, 23 m north: 100 frames
COURSE = np.concatenate([np.zeros(20), np.linspace(0, -90, 16), np.full(25, -90.0), np.linspace(-90, 0, 16),
                         np.zeros(23)]) % 360  # fmt: skip
SPEED_KMH = np.full(len(COURSE), 90.0)


def _write_motion(folder, course=COURSE, speed=SPEED_KMH, lines=None):
    """speed_course_coord.txt as DR(eye)VE ships it: tab-separated, lat/lon only once a second (empty otherwise)."""
    lines = lines or [f"{t}\t{s:.2f}\t{c:.2f}" + ("\t44.6\t10.9" if t % 25 == 0 else "\t\t")
                      for t, (s, c) in enumerate(zip(speed, course, strict=True))]  # fmt: skip
    (folder / "speed_course_coord.txt").write_text("\n".join(lines) + "\n")


def _turns(commands):
    """The runs of equal commands: [(command name, first frame, last frame)]."""
    edges = np.flatnonzero(np.diff(commands)) + 1
    starts, ends = np.concatenate([[0], edges]), np.concatenate([edges, [len(commands)]]) - 1
    return [(COMMANDS[commands[a]], int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


def test_commands_from_the_speed_and_course_file(tmp_path):
    truth = write_dreyeve(tmp_path, 3, n=len(COURSE), unrolled=True)
    _write_motion(truth["folder"])
    ep = open_sequence(truth["folder"])
    turns = _turns(ep.commands)
    # the left turn (metres 20-35) is `left` from 17 m before it to its exit (frames 3-36), the right (61-76) likewise
    assert [c for c, _, _ in turns] == ["follow", "left", "follow", "right", "follow"]
    (_, l0, l1), (_, r0, r1) = turns[1], turns[3]
    assert 1 <= l0 <= 5 and 36 <= l1 <= 40 and 42 <= r0 <= 46 and 77 <= r1 <= 81
    np.testing.assert_allclose(ep.speed, 25.0)
    # a course lost for a while holds the last one (a NaN speed: standing still)
    course, speed = COURSE.copy(), SPEED_KMH / 3.6
    course[50:55], speed[80:82] = np.nan, np.nan
    np.testing.assert_array_equal(commands_from_speed_course(speed, course, FPS), ep.commands)


def test_a_file_without_course_is_refused(tmp_path, capsys):
    truth = write_dreyeve(tmp_path, 3, n=4, unrolled=True)
    _write_motion(truth["folder"], lines=["0\t1.0\t0", "1\t1.0", "2\t1.0\t0", "3\t1.0\t0"])
    assert main(["prepare", "--root", str(tmp_path), "--cache", str(tmp_path / "cache"), "--reader", "dreyeve"]) == 2
    assert "speed_course_coord.txt: line 2: expected frame, speed and course columns" in capsys.readouterr().err
    _write_motion(truth["folder"], lines=[f"{t}\t1.0\tnan" for t in range(4)])
    with pytest.raises(DataError, match="speed_course_coord.txt: course_deg: no finite course"):
        open_sequence(truth["folder"])
    assert not (tmp_path / "cache").exists()


def test_the_intention_branched_model_trains_on_dreyeve(tmp_path):
    for seq in (1, 40):
        _write_motion(write_dreyeve(tmp_path / "dr", seq, n=len(COURSE), unrolled=True)["folder"])
    cache = tmp_path / "cache"
    prepare(root=str(tmp_path / "dr"), cache=str(cache), reader="dreyeve", full_size=32, coarse_size=16, sigma=2.0,
            window=1, flow_scale=2.0, compression=None)  # fmt: skip
    frames = read_index(cache)["episodes"]["dreyeve_01"]["command_frames"]
    assert frames["left"] > 20 and frames["right"] > 20 and frames["straight"] == frames["none"] == 0
    model = IntentionBranched(domains=["rgb"], frames=4, coarse_size=16, full_size=32, crop_size=16, width=0.125)
    before = [{k: v.detach().clone() for k, v in branch.named_parameters()} for branch in model.intentions]
    data = GazeDataModule(str(cache), domains="rgb", clip_length=4, batch_size=24, flip=0.0)
    trainer = Trainer(max_steps=2, limit_val_batches=0, logger=False, enable_checkpointing=False,
                      enable_progress_bar=False, enable_model_summary=False)  # fmt: skip
    trainer.fit(SaliencyTask(model, lr=1e-2), data)

    def moved(i):
        now = dict(model.intentions[i].named_parameters())
        return any(not torch.equal(v, now[k]) for k, v in before[i].items())

    # the turns' frames train their branches; DR(eye)VE marks no junctions, so `straight` is never trained
    assert moved(FOLLOW) and moved(LEFT) and moved(RIGHT) and not moved(STRAIGHT)
