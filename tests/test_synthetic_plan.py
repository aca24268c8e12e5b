"""`synth`'s plan: red-light starts stratified over each recording set, honoured by record_episode."""

import pytest

from gazeattn.errors import GazeattnError
from gazeattn.synthetic import Mount, Population, RecordingSet, RecordingSpec, SynthConfig
from gazeattn.synthetic.command import plan_units, red_starts
from gazeattn.synthetic.episodes import record_episode


@pytest.mark.parametrize(
    ("episodes", "share", "expected"),
    [(4, 0.3, [1]), (8, 0.3, [1, 4]), (16, 0.3, [1, 4, 8, 11, 14]), (5, 0.0, []), (3, 1.0, [0, 1, 2]),
     (10, 0.5, [0, 2, 4, 6, 8])],
)  # fmt: skip
def test_red_starts_spread_a_share_evenly(episodes, share, expected):
    chosen = [k for k in range(episodes) if red_starts(k, share)]
    assert chosen == expected
    assert abs(len(chosen) - share * episodes) <= 0.5 + 1e-9  # every set holds its share, to the nearest episode


def test_each_set_of_the_plan_gets_its_own_share():
    spec = RecordingSpec(sets=[RecordingSet("a", episodes=8), RecordingSet("b", episodes=4)], red_start=0.3)
    units = plan_units(SynthConfig(out="unused", recordings=spec, cil=None))
    assert [u.name for u in units if u.red_start] == ["a_e01", "a_e04", "b_e01"]


def test_red_start_share_out_of_range_is_refused():
    cfg = SynthConfig(out="unused", recordings=RecordingSpec(red_start=1.5), cil=None)
    with pytest.raises(GazeattnError, match="recordings.red_start"):
        cfg.check()


@pytest.mark.parametrize("red", [True, False])
def test_record_episode_begins_waiting_exactly_when_asked(red):
    spec = RecordingSpec(width=64, height=48, frames=5)
    first = next(iter(record_episode("r_e00", "Town01", "ClearNoon", spec, Mount(), Population((0, 0), (0, 0)), 3,
                                     red_start=red)))  # fmt: skip
    assert first.frame.traffic is red
    assert first.frame.reason == ("light" if red else "free")  # held by the light, or free to drive off
