"""Where the agents look (`gazeattn attribution`): IntegratedGradients of tiny agent runs against the gaze maps of
their test frames (invariants of the maps), the per-agent intervals and verdicts on hand-made per-frame scores,
and the command's files."""

from __future__ import annotations

import numpy as np
import pytest
from drive_helpers import agent_run
from driving_helpers import write_attention, write_cil_root, write_mean_map

from gazeattn.cli import main
from gazeattn.errors import GazeattnError
from gazeattn.reports.attribution import RunAttribution, attribute_run, summarise, write_attribution


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("attribution")
    root = write_cil_root(tmp / "cil", train_files=1, val_files=2, rows=10)
    write_attention(root, "SeqVal")  # a centred blob, 0 towards the corners
    write_mean_map(root)
    return {"root": root, **{k: agent_run(tmp / k / "seed1", k, root, dual=k.startswith("dual"))
                             for k in ("raw", "hard", "baseline", "dual", "dual_raw")}}


def test_maps_of_each_input_on_evenly_spaced_test_frames(runs):
    raw = attribute_run(runs["raw"], frames=5, steps=8)
    assert (raw.agent, raw.seed) == ("raw", 1)
    assert raw.frames.shape == (5, 88, 200, 3) and raw.frames.dtype == np.uint8
    assert raw.maps.shape == raw.gaze.shape == (5, 88, 200) and raw.cc.shape == raw.kld.shape == (5,)
    assert (raw.maps >= 0).all() and (raw.maps.reshape(5, -1).sum(1) > 0).all()
    assert np.all(np.abs(raw.cc) <= 1) and np.all(raw.kld >= 0)
    outside = raw.gaze == 0  # the blob's zero corners
    assert outside.any() and raw.maps[outside].max() > 0  # the raw agent sees the whole frame
    hard = attribute_run(runs["hard"], frames=5, steps=8)
    np.testing.assert_array_equal(hard.frames, raw.frames)  # the same rows for every run of the same data
    assert hard.maps[outside].max() == 0  # the hard agent's input is black there: nothing to attribute
    baseline = attribute_run(runs["baseline"], frames=5, steps=8)
    assert baseline.maps[:, :, 0].max() == 0  # the mean map rises from 0 at the left edge
    for k in ("dual", "dual_raw"):  # both stacks' inputs attributed
        assert attribute_run(runs[k], frames=5, steps=8).maps.shape == (5, 88, 200)


def _scores(agent: str, seed: int, cc: float, rng: np.random.Generator) -> RunAttribution:
    n = 40
    c = np.clip(cc + 0.02 * rng.standard_normal(n), -1, 1)
    z = np.zeros((n, 2, 2))
    return RunAttribution(f"{agent}{seed}", agent, seed, c, 1.0 - c, z[..., None].repeat(3, -1).astype(np.uint8),
                          z, z)


def test_a_clear_gain_over_raw_is_supported_and_a_tie_is_undecided():
    rng = np.random.default_rng(0)
    results = [_scores(a, s, cc, rng) for a, cc in (("raw", 0.2), ("dual", 0.5), ("hard", 0.2))
               for s in (1, 2, 3, 4, 5)]
    summary = summarise(results)
    assert list(summary) == ["raw", "hard", "dual"]  # Table II's order
    assert summary["raw"]["cc"].value == pytest.approx(0.2, abs=0.01) and summary["raw"]["cc_vs_raw"] is None
    dual = summary["dual"]
    assert dual["seeds"] == 5 and dual["frames"] == 40
    assert dual["cc_vs_raw"].diff == pytest.approx(0.3, abs=0.01) and dual["cc_vs_raw"].verdict == "supported"
    assert dual["kld_vs_raw"].verdict == "supported"  # KLD = 1 - CC here: lower, "below" raw
    assert summary["hard"]["cc_vs_raw"].verdict.startswith("undecided")


def test_the_command_writes_table_csv_and_figure(runs, tmp_path, capsys):
    out = tmp_path / "out"
    pattern = str(runs["raw"].parent.parent / "*" / "seed1")
    assert main(["attribution", "--runs", f"[{pattern}]", "--out", str(out), "--frames", "3", "--steps", "4"]) == 0
    text = (out / "attribution.md").read_text()
    assert "| raw | 1 | 3 |" in text and "| dual_raw | 1 | 3 |" in text and "![examples](fig_attribution.png)" in text
    assert (out / "fig_attribution.png").stat().st_size > 0
    header = (out / "attribution.csv").read_text().splitlines()[0]
    assert header.startswith("agent,seeds,frames,cc,cc_low,cc_high,cc_vs_raw")
    assert main(["attribution", "--runs", f"[{tmp_path / 'nothing'}]", "--out", str(out)]) == 2
    assert "nothing" in capsys.readouterr().err.strip().splitlines()[-1]


def test_no_results_is_refused(tmp_path):
    with pytest.raises(GazeattnError, match="^runs: no agent runs"):
        write_attribution([], tmp_path)
    assert list(tmp_path.iterdir()) == []  # nothing written
