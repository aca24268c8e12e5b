"""Commands from the vehicle's motion, on hand-made tracks with known turns (1 m between frames unless said)."""

import math

import numpy as np
import pytest

from gazeattn.data.commands_from_motion import commands_from_track, heading_change, track_from_speed_course
from gazeattn.vocab import COMMAND_INDEX

FOLLOW, LEFT, RIGHT, STRAIGHT = (COMMAND_INDEX[c] for c in ("follow", "left", "right", "straight"))


def drive(pieces, step=1.0):
    """Positions (N, 2) (CARLA x forward, y right) and yaw (N,) degrees of a path of pieces, one frame every `step`
    metres: ("line", length) or ("arc", length, degrees) of constant curvature, positive degrees turning right
    (clockwise); lengths are whole steps."""
    x, y, h = 0.0, 0.0, 0.0
    pts, yaws = [(x, y)], [h]
    for piece in pieces:
        length = piece[1]
        rate = 0.0 if piece[0] == "line" else math.radians(piece[2]) / length  # radians per metre
        for _ in range(int(round(length / step))):
            h_mid = h + math.degrees(rate * step / 2)  # exact chord of the arc
            chord = step if rate == 0 else 2 * math.sin(abs(rate) * step / 2) / abs(rate)
            x, y = x + chord * math.cos(math.radians(h_mid)), y + chord * math.sin(math.radians(h_mid))
            h += math.degrees(rate * step)
            pts.append((x, y))
            yaws.append(h)
    return np.array(pts), np.array(yaws)


def spans(commands):
    """[(command, first frame, last frame)] of runs of one command."""
    out, start = [], 0
    for i in range(1, len(commands) + 1):
        if i == len(commands) or commands[i] != commands[start]:
            out.append((int(commands[start]), start, i - 1))
            start = i
    return out


def test_straight_line_is_follow():
    xy, yaw = drive([("line", 200)])
    assert (commands_from_track(xy, yaw) == FOLLOW).all()
    assert (commands_from_track(xy) == FOLLOW).all()
    np.testing.assert_allclose(heading_change(xy), 0.0, atol=1e-9)


@pytest.mark.parametrize(("deg", "turn"), [(-90, LEFT), (90, RIGHT)])
def test_a_90_degree_junction_turn(deg, turn):
    # 50 m, a 90-degree turn over 15 m of arc (radius 9.55 m, s = 50..65), 50 m. Over the 35 m stretch
    # (10 m behind, 25 m ahead) the change reaches 45 degrees once 7.5 m of the arc are inside it:
    # from s = 32.5 (17.5 m before the turn) to s = 67.5 (2.5 m past its exit)
    xy, yaw = drive([("line", 50), ("arc", 15, deg), ("line", 50)])
    assert len(xy) == 116
    cmd = commands_from_track(xy, yaw)
    assert spans(cmd) == [(FOLLOW, 0, 32), (turn, 33, 67), (FOLLOW, 68, 115)]
    change = heading_change(xy, yaw)
    assert change[50] == pytest.approx(deg)  # s = 50: the stretch [40, 75] holds the whole arc
    assert change[30] == pytest.approx(deg / 3, abs=0.05)  # [20, 55]: 5 of its 15 m (less the chords' shortfall)
    assert abs(change[32]) < 45 <= abs(change[33])
    # from the positions alone (no yaw): the same turn, boundaries within a frame
    (c0, a0, b0), (c1, a1, b1), (c2, _, _) = spans(commands_from_track(xy))
    assert (c0, c1, c2) == (FOLLOW, turn, FOLLOW) and abs(a1 - 33) <= 1 and abs(b1 - 67) <= 1


@pytest.mark.parametrize("radius", [150.0, 50.0])
def test_a_gentle_curve_stays_follow(radius):
    # a bend of 90 degrees in all, but of radius 150 m (50 m): 35 m of it turn the heading by 13.4 (40.1) degrees
    xy, yaw = drive([("line", 30), ("arc", round(radius * math.pi / 2), -90), ("line", 30)])
    radius = round(radius * math.pi / 2) / (math.pi / 2)  # whole metres of arc
    assert (commands_from_track(xy, yaw) == FOLLOW).all()
    assert np.abs(heading_change(xy, yaw)).max() == pytest.approx(math.degrees(35 / radius), abs=0.01)
    assert (commands_from_track(xy) == FOLLOW).all()


def test_a_lane_change_stays_follow():
    # 3.5 m sideways over 30 m (a cosine S-curve): the heading swings about 10 degrees and comes back
    x = np.arange(0.0, 120.0)
    y = np.where(x < 40, 0.0, np.where(x > 70, 3.5, 1.75 * (1 - np.cos(np.pi * (x - 40) / 30))))
    xy = np.stack([x, y], axis=1)
    assert np.abs(heading_change(xy)).max() < 12
    assert (commands_from_track(xy) == FOLLOW).all()


def test_waiting_at_the_stop_line_carries_the_turn():
    # the car waits 20 frames at s = 40 (10 m before a left turn): those frames are already 'left'
    xy, yaw = drive([("line", 50), ("arc", 15, -90), ("line", 50)])
    xy, yaw = np.insert(xy, 40, np.repeat(xy[40:41], 20, 0), axis=0), np.insert(yaw, 40, np.full(20, yaw[40]))
    yaw[40:61] = np.random.default_rng(0).uniform(-180, 180, 21)  # a GPS course at a standstill is noise
    cmd = commands_from_track(xy, yaw)
    assert (cmd[40:61] == LEFT).all() and cmd[32] == FOLLOW and (cmd[33:40] == LEFT).all()


def test_known_junctions_give_straight_and_keep_bends_follow():
    xy, yaw = drive([("line", 100)])
    junction = (np.arange(101) >= 50) & (np.arange(101) <= 66)  # a junction over s = 50..66
    cmd = commands_from_track(xy, yaw, junction)
    assert spans(cmd) == [(FOLLOW, 0, 24), (STRAIGHT, 25, 66), (FOLLOW, 67, 100)]  # 25 m before it to its exit
    # a left turn inside that junction is 'left' (the approach before it reaches 45 degrees: 'straight')
    xy, yaw = drive([("line", 50), ("arc", 15, -90), ("line", 50)])
    junction = (np.arange(116) >= 50) & (np.arange(116) <= 65)
    assert spans(commands_from_track(xy, yaw, junction)) == [
        (FOLLOW, 0, 24), (STRAIGHT, 25, 32), (LEFT, 33, 67), (FOLLOW, 68, 115)
    ]  # fmt: skip
    # the same turn where no junction is (a bend of the road): 'follow' throughout
    assert (commands_from_track(xy, yaw, np.zeros(116, bool)) == FOLLOW).all()


def test_speed_and_course_as_dreyeve_gives_them():
    # 25 fps; 10 m/s north for 4 s, a right turn of radius 10 m (course +90 degrees over 1.571 s), 4 s east;
    # then a stop of 2 s whose course is noise
    fps, v = 25.0, 10.0
    turn_frames = int(round(10 * math.pi / 2 / v * fps))  # 39
    course = np.concatenate([np.zeros(100), np.linspace(0, 90, turn_frames), np.full(100, 90.0),
                             np.random.default_rng(1).uniform(0, 360, 50)])  # fmt: skip
    speed = np.concatenate([np.full(100 + turn_frames + 100, v), np.zeros(50)])
    xy = track_from_speed_course(speed, course, fps)
    assert xy[100 + turn_frames + 99] == pytest.approx([10 + 40, 10 + 40], abs=0.6)  # (north, east) after the turn
    cmd = commands_from_track(xy, course)
    (c0, _, e0), (c1, a1, b1), (c2, _, e2) = spans(cmd)
    assert (c0, c1, c2) == (FOLLOW, RIGHT, FOLLOW) and e2 == len(cmd) - 1
    # the turn starts at frame 100 (s = 40 m): 'right' from about 17 m before it (frame 57) to 2 m after its exit
    assert abs(a1 - 57) <= 2 and abs(b1 - (100 + turn_frames + 5)) <= 2


def test_bad_arguments():
    with pytest.raises(ValueError, match=r"xy: expected shape \(N, 2\)"):
        commands_from_track(np.zeros(5))
    with pytest.raises(ValueError, match=r"heading_deg: expected shape \(3,\)"):
        commands_from_track(np.zeros((3, 2)), np.zeros(4))
    with pytest.raises(ValueError, match=r"turn_deg"):
        commands_from_track(np.zeros((3, 2)), turn_deg=0)
    assert (commands_from_track(np.zeros((4, 2))) == FOLLOW).all()  # never moved
