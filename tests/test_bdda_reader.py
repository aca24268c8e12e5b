"""BDD-A: camera and gaze-map videos per split folder -> episodes paired by time, letterbox cut, into the cache."""

import json

import h5py
import numpy as np
import pytest
from dataset_fixtures import bdda_peak, write_bdda

from gazeattn.cli import main
from gazeattn.data.episodes import open_episodes
from gazeattn.errors import DataError, GazeattnError
from gazeattn.vocab import COMMAND_INDEX

SIZES = ["--full_size", "16", "--coarse_size", "8", "--sigma", "1.5", "--window", "1", "--compression", "null"]


def _nearest(frame, truth):
    """Index of the truth frame (n, H, W, 3) closest to a decoded frame."""
    return int(np.argmin(np.abs(truth.astype(float) - frame).mean(axis=(1, 2, 3))))


def test_frames_paired_by_time_and_the_letterbox_cut(tmp_path):
    # camera 30 fps, maps 20 fps, 1 s each; maps 32x24 around the 32x18 view (rows 3..20)
    truth = write_bdda(tmp_path, "training", 7, cam_fps=30, map_fps=20, seconds=1.0)
    (ep,) = open_episodes("bdda", tmp_path)
    assert (ep.name, ep.source, ep.split, ep.width, ep.height, ep.fps, ep.num_frames) == (
        "bdda_7", "bdda", "train", 32, 18, 20.0, 20,
    )  # fmt: skip
    assert ep.meta["map_crop"] == [3, 18] and ep.gaze is None and not ep.has_fixations and ep.fixations is None
    np.testing.assert_array_equal(ep.commands, COMMAND_INDEX["none"])
    frames, maps = np.stack(list(ep.frames())), np.stack(list(ep.maps()))
    assert frames.shape == (20, 18, 32, 3) and maps.shape == (20, 18, 32)
    # output frame k is at t = k / 20 s: camera frame floor(1.5 k), map frame k
    assert [_nearest(f, truth["frames"]) for f in frames] == [int(1.5 * k) for k in range(20)]
    for k in (0, 9, 19):
        y, x = np.unravel_index(np.argmax(maps[k]), maps[k].shape)
        py, px = bdda_peak(k / 20, 32, 18)
        assert abs(y - py) <= 1 and abs(x - px) <= 1  # in camera-view rows: the bars are cut off
    # Xia's 3 Hz sampling: t = 0, 1/3, 2/3 s -> camera frames 0, 10, 20
    (ep3,) = open_episodes("bdda", tmp_path, sample_hz=3)
    assert ep3.num_frames == 3
    assert [_nearest(f, truth["frames"]) for f in ep3.frames()] == [0, 10, 20]


def test_crop_offset_is_a_config_value(tmp_path):
    write_bdda(tmp_path, "training", 1, seconds=0.2, map_crop_y=1)  # the view starts at row 1, not 3
    (ep,) = open_episodes("bdda", tmp_path, map_crop_y=1)
    m = next(ep.maps())
    assert abs(np.unravel_index(np.argmax(m), m.shape)[0] - 9) <= 1
    with pytest.raises(GazeattnError, match=r"map_crop_y: 7 puts the 18 rows of the view outside the 24-row map"):
        open_episodes("bdda", tmp_path, map_crop_y=7)


def test_splits_and_the_exclusion_list(tmp_path):
    for split, vid in (("training", 2), ("training", 60), ("validation", 1738), ("testing", 1)):
        write_bdda(tmp_path, split, vid, seconds=0.2)
    eps = open_episodes("bdda", tmp_path)
    assert [(e.name, e.split) for e in eps] == [("bdda_2", "train"), ("bdda_60", "train"), ("bdda_1738", "val"),
                                                ("bdda_1", "test")]  # fmt: skip
    exclude = tmp_path / "exclude_videos.json"  # SCOUT's file: ids per split folder name
    exclude.write_text(json.dumps({"training": [60, 83], "validation": [1738], "test": [1]}))
    assert [e.name for e in open_episodes("bdda", tmp_path, exclude=str(exclude))] == ["bdda_2"]
    exclude.write_text(json.dumps({"train": [1]}))
    with pytest.raises(DataError, match=r"exclude_videos.json: unknown split 'train'"):
        open_episodes("bdda", tmp_path, exclude=str(exclude))


def test_prepare_marks_fixations_not_available(tmp_path, capsys):
    write_bdda(tmp_path / "bdda", "training", 2, seconds=0.4)
    write_bdda(tmp_path / "bdda", "test", 5, seconds=0.4)
    cache = tmp_path / "cache"
    assert main(["prepare", "--root", str(tmp_path / "bdda"), "--cache", str(cache), "--reader", "bdda", *SIZES]) == 0
    out = capsys.readouterr().out
    assert "fixation points (episodes): none 2; NSS, IG and AUC-Judd are not available" in out
    index = json.loads((cache / "index.json").read_text())
    assert {k: (e["split"], e["fixations"]) for k, e in index["episodes"].items()} == {
        "bdda_2": ("train", "none"), "bdda_5": ("test", "none"),
    }  # fmt: skip
    with h5py.File(cache / "episodes" / "bdda_2.h5", "r") as h5:
        assert h5.attrs["fixations"] == "none" and h5["target"].shape == (12, 16, 16)  # 0.4 s at 29 Hz
        assert not h5["fixation_valid"][()].any() and not h5["empty"][()].any()
        np.testing.assert_allclose(h5["target"][()].sum(axis=(1, 2)), 1.0, atol=1e-5)


def test_a_missing_map_video_is_one_line(tmp_path, capsys):
    write_bdda(tmp_path / "bdda", "training", 2, seconds=0.2)
    write_bdda(tmp_path / "bdda", "training", 3, seconds=0.2, map_video=False)
    cache = tmp_path / "cache"
    assert main(["prepare", "--root", str(tmp_path / "bdda"), "--cache", str(cache), "--reader", "bdda", *SIZES]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("gazeattn: error: ")
    assert "training/gazemap_videos/3_pure_hm.mp4: missing file (the gaze-map video of camera_videos/3.mp4" in err
    assert not cache.exists()


def _vehicle_xlsx(path, frames, speed_kmh, course, header=None, shuffle=True):
    """A SCOUT vehicle_data/<id>.xlsx: an unnamed index column, then SCOUT's columns; rows shuffled."""
    from openpyxl import Workbook

    wb = Workbook()
    sheet = wb.active
    sheet.append(header or [None, "frame", "speed (km/h)", "course", "lat", "lon", "lat_m", "lon_m", "lat action",
                            "acc (m/s2)", "context"])
    order = np.random.default_rng(0).permutation(len(frames)) if shuffle else np.arange(len(frames))
    for i in order:
        sheet.append([int(i), int(frames[i]), float(speed_kmh[i]), float(course[i]), 37.8, -122.2, 0.0, 0.0, "", 0.0,
                      "unsignalized;yield;0"])
    path.parent.mkdir(parents=True, exist_ok=True)
    wb.save(path)


def test_commands_and_speed_from_scout_vehicle_data(tmp_path):
    """A right turn at 10 m/s: heading 0 deg for 80 map frames, 0 -> 90 over the next 28, then 90 (29 fps)."""
    write_bdda(tmp_path / "bdda", "training", 7, seconds=6.0)
    write_bdda(tmp_path / "bdda", "training", 8, seconds=0.2)  # no vehicle file: commands none, no speed
    n = 174  # map frames of 6 s at 29 fps
    course = np.clip((np.arange(n) - 80) / 28, 0, 1) * 90.0
    _vehicle_xlsx(tmp_path / "vehicle" / "7.xlsx", np.arange(n), np.full(n, 36.0), course)
    episodes = {e.name: e for e in open_episodes("bdda", str(tmp_path / "bdda"), vehicle_data=str(tmp_path / "vehicle"))}
    turn = episodes["bdda_7"]
    assert len(turn.commands) == n and turn.meta["commands"] == "derived from vehicle data"
    np.testing.assert_allclose(turn.speed, 10.0)  # 36 km/h
    # frame k at s = k x 10/29 m: the turn (s 27.6-37.2 m) within 25 m ahead / 10 m behind gives `right`
    assert turn.commands[0] == turn.commands[-1] == COMMAND_INDEX["follow"]
    assert (turn.commands[50:100] == COMMAND_INDEX["right"]).all()
    assert set(turn.commands.tolist()) == {COMMAND_INDEX["follow"], COMMAND_INDEX["right"]}
    other = episodes["bdda_8"]
    assert (other.commands == COMMAND_INDEX["none"]).all() and other.speed is None
    assert other.meta["commands"] == "none (no vehicle data)"


def test_a_vehicle_file_without_course_is_one_line(tmp_path, capsys):
    write_bdda(tmp_path / "bdda", "training", 7, seconds=0.2)
    _vehicle_xlsx(tmp_path / "vehicle" / "7.xlsx", np.arange(6), np.full(6, 36.0), np.zeros(6),
                  header=[None, "frame", "speed (km/h)", "heading"])
    cache = tmp_path / "cache"
    assert main(["prepare", "--root", str(tmp_path / "bdda"), "--cache", str(cache), "--reader", "bdda",
                 "--reader_options", f"{{vehicle_data: {tmp_path / 'vehicle'}}}", *SIZES]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vehicle/7.xlsx: no column 'course'" in err[0]
    assert not cache.exists()
