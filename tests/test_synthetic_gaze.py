"""The gaze observer: fixations land on the pixels of what they fixate, with the statistics the issue asks."""

import collections

import numpy as np
import pytest

from gazeattn.geometry import carla_transform, intrinsics, project
from gazeattn.synthetic import Mount, Population, RecordingSpec, observer
from gazeattn.synthetic.episodes import record_episode
from gazeattn.vocab import COMMAND_INDEX

# one worker: the module-scoped set-up is built once (under xdist, once per worker that runs one of these)
pytestmark = pytest.mark.xdist_group("synthetic_gaze")

W, H = 128, 64
SPEC = RecordingSpec(width=W, height=H, fov=90.0, frames=300)


@pytest.fixture(scope="module")
def frames():
    out = []
    for k in range(4):
        out += list(record_episode(f"g_e{k}", "Town01", "ClearNoon", SPEC, Mount(), Population((8, 12), (25, 35)), 7,
                                   ids=True))
    return out


def _uv(rf):
    pose = carla_transform(rf.location, rf.rotation)
    uv, ok = project(rf.glance.point[None], pose, intrinsics(W, H, 90.0), W, H)
    return uv[0], bool(ok[0])


def test_fixated_objects_are_under_the_projected_gaze(frames):
    hits = collections.Counter()
    for rf in frames:
        g = rf.glance
        if g.obj > 0:
            uv, ok = _uv(rf)
            assert ok, g.target  # object fixations are on visible things
            u, v = uv.astype(int)
            hits[g.target, bool(rf.ids[v, u] == g.obj)] += 1
    on = sum(n for (_, hit), n in hits.items() if hit)
    total = sum(hits.values())
    assert total > 200
    assert on / total > 0.85, hits  # the rest: occluded by a nearer object or fixational jitter at an edge
    kinds = {kind for kind, _ in hits}
    assert {"light", "distractor"} <= kinds


def test_tracker_loss_and_out_of_view_shares(frames):
    lost = np.array([not np.isfinite(rf.glance.point).all() for rf in frames])
    assert 0.003 < lost.mean() < 0.05
    assert all(rf.glance.target == "lost" for rf, x in zip(frames, lost, strict=True) if x)
    outside = np.array([not lost[i] and not _uv(rf)[1] for i, rf in enumerate(frames)])
    assert outside.mean() < 0.05  # rare: about 1.4% over the demo's 4,200 frames (the paper: 1.36%)
    assert all(rf.glance.target == "offview" for rf, x in zip(frames, outside, strict=True) if x)


def test_offview_glances_leave_the_image(monkeypatch):
    monkeypatch.setattr(observer, "OFFVIEW_RATE", 0.5)
    glances = [rf for rf in record_episode("o_e0", "Town01", "CloudyNoon", SPEC, Mount(), Population((2, 3), (5, 8)), 1)]
    off = [rf for rf in glances if rf.glance.target == "offview"]
    assert len(off) > 0.2 * len(glances)
    for rf in off:
        assert not _uv(rf)[1]  # outside the camera's view, a few metres beside the car
        assert 2.0 < np.linalg.norm(rf.glance.point[:2] - rf.frame.pos) < 9.0


def test_fixations_last_a_few_hundred_milliseconds(frames):
    targets = [(rf.glance.target, rf.glance.obj) for rf in frames]
    runs, n = [], 1
    for a, b in zip(targets, targets[1:], strict=False):
        if a == b and a[0] not in ("saccade", "lost"):
            n += 1
        else:
            runs.append(n)
            n = 1
    runs = np.array(runs) / SPEC.fps
    assert 0.15 < runs.mean() < 1.2


def test_gaze_follows_the_command_and_waiting_invites_distractors(frames):
    u = collections.defaultdict(list)
    share = collections.defaultdict(collections.Counter)
    for rf in frames:
        uv, ok = _uv(rf)
        share[rf.frame.traffic][rf.glance.target] += 1
        if ok and not rf.frame.traffic:
            u[rf.frame.command].append(uv[0])
    left, right = np.mean(u[COMMAND_INDEX["left"]]), np.mean(u[COMMAND_INDEX["right"]])
    assert right - left > 0.1 * W and left < W / 2  # a left turn draws the gaze to the left
    waiting, driving = share[True], share[False]
    assert sum(waiting.values()) > 100
    assert waiting["distractor"] / sum(waiting.values()) > 2 * driving["distractor"] / sum(driving.values())
    assert driving["road"] / sum(driving.values()) > 0.2
