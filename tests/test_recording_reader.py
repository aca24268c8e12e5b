import json

import cv2
import numpy as np
import pytest
from gaze_data_helpers import edit_csv, write_recording

from gazeattn.data.episodes import open_episodes
from gazeattn.data.recording import open_recording
from gazeattn.errors import DataError
from gazeattn.geometry import project


def test_reads_back_what_was_written(tmp_path):
    cmds = ["follow", "left", "right", "straight", "none", "follow"]
    labels = ["driving", "traffic", "driving", "driving", "traffic", "driving"]
    truth = write_recording(tmp_path, "ep_a", n=6, commands=cmds, labels=labels, nan_rows=(2,))
    (ep,) = open_episodes("recording", tmp_path)
    assert (ep.name, ep.source, ep.town, ep.fps, ep.width, ep.height, ep.num_frames) == (
        "ep_a", "recording", "Town01", 25.0, 48, 32, 6,
    )  # fmt: skip
    np.testing.assert_array_equal(ep.commands, [0, 1, 2, 3, 4, 0])
    np.testing.assert_array_equal(ep.driving, [True, False, True, True, False, True])
    np.testing.assert_allclose(ep.speed, 5.0)
    frames = np.stack(list(ep.frames()))
    np.testing.assert_array_equal(frames, truth["frames"])  # PNG is lossless, RGB order kept
    np.testing.assert_allclose(ep.gaze.cam_to_world, truth["pose"], atol=1e-6)
    np.testing.assert_allclose(ep.gaze.K, truth["K"])
    assert np.isnan(ep.gaze.gaze_world[2]).all()
    # the gaze projects back to the pixels it was made from
    for t in (0, 1, 3, 5):
        uv, valid = project(ep.gaze.gaze_world[t : t + 1], ep.gaze.cam_to_world[t], ep.gaze.K, 48, 32)
        assert valid[0]
        np.testing.assert_allclose(uv[0], truth["uv"][t], atol=1e-4)


def test_episodes_sorted_and_hidden_folders_ignored(tmp_path):
    write_recording(tmp_path, "b", n=3)
    write_recording(tmp_path, "a", n=3)
    (tmp_path / "recordings" / ".b.tmp").mkdir()
    assert [e.name for e in open_episodes("recording", tmp_path)] == ["a", "b"]


def _bad(tmp_path, fn, match):
    truth = write_recording(tmp_path, "ep", n=4)
    fn(truth["folder"])
    with pytest.raises(DataError, match=match) as err:
        open_recording(truth["folder"])
    assert "\n" not in str(err.value)
    return str(err.value)


def test_row_count_differs_from_frames(tmp_path):
    msg = _bad(tmp_path, lambda f: edit_csv(f / "gaze.csv", lambda r: r[:-1]), "3 rows, but meta.json says 4")
    assert msg.startswith(str(tmp_path / "recordings" / "ep" / "gaze.csv"))


def test_missing_column(tmp_path):
    def drop(rows):
        i = rows[0].index("label")
        return [r[:i] + r[i + 1 :] for r in rows]

    _bad(tmp_path, lambda f: edit_csv(f / "gaze.csv", drop), r"gaze.csv: missing column 'label'")


def test_unknown_command_and_label(tmp_path):
    def set_col(col, value):
        def fn(rows):
            rows[2][rows[0].index(col)] = value
            return rows

        return fn

    _bad(
        tmp_path,
        lambda f: edit_csv(f / "gaze.csv", set_col("command", "uturn")),
        r"line 3: column 'command': unknown command 'uturn'",
    )
    _bad(
        tmp_path,
        lambda f: edit_csv(f / "gaze.csv", set_col("label", "parked")),
        r"line 3: column 'label': unknown label 'parked'",
    )
    _bad(
        tmp_path, lambda f: edit_csv(f / "gaze.csv", set_col("cam_x", "abc")), r"column 'cam_x': not a number"
    )


def test_meta_and_frames_problems(tmp_path):
    def no_field(f):
        meta = json.loads((f / "meta.json").read_text())
        del meta["fov"]
        (f / "meta.json").write_text(json.dumps(meta))

    _bad(tmp_path, no_field, r"meta.json: missing field 'fov'")
    _bad(
        tmp_path,
        lambda f: (f / "frames" / "000002.png").unlink(),
        r"000002.png: missing frame \(1 of 4 missing\)",
    )
    _bad(tmp_path, lambda f: (f / "gaze.csv").unlink(), r"gaze.csv: missing file")


def test_unreadable_image_fails_when_read(tmp_path):
    truth = write_recording(tmp_path, "ep", n=3)
    (truth["folder"] / "frames" / "000001.png").write_bytes(b"not a png")
    ep = open_recording(truth["folder"])
    with pytest.raises(DataError, match=r"000001.png: unreadable image"):
        list(ep.frames())
    cv2.imwrite(str(truth["folder"] / "frames" / "000001.png"), np.zeros((5, 5, 3), np.uint8))
    with pytest.raises(DataError, match=r"000001.png: image is 5x5, expected 48x32"):
        list(open_recording(truth["folder"]).frames())
