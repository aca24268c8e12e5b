"""Table I across data sets on hand-made runs: one row file per test data set in a run, the data-set column, and
the intention-branched model compared with each model only on the same test data set."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from gazeattn.models.mean_map import MeanMap
from gazeattn.reports import table1
from gazeattn.runs import (
    read_table1_row,
    read_test_scores,
    row_suffix,
    suffix_of_row,
    table1_row_files,
    write_table1_row,
    write_test_scores,
)
from gazeattn.tasks.saliency import SaliencyTask

IB, PLAIN, MLNET = "Intention-Branched DR(eye)VE", "DR(eye)VE", "MLNet"
N = 20
DRIVING = np.arange(N) % 2 == 0
WIGGLE = 0.05 * np.sin(np.arange(N))


def _run(run, name, dataset, kld, suffix=None, episode=None):
    """A run's row and test frames on one data set (`suffix`: its row files' suffix, None: table1_row.csv)."""
    cc = 0.5 + WIGGLE
    write_table1_row(run, {"model": name, "kld": kld.mean(), "cc": cc.mean(), "kld_driving": kld[DRIVING].mean(),
                           "cc_driving": cc[DRIVING].mean(), "dataset": dataset}, suffix)
    write_test_scores(run, {"kld": kld, "cc": cc, "driving": DRIVING, "command": np.zeros(N),
                            "episode": np.zeros(N), "frame": np.arange(N)}, [episode or f"{dataset}_1"], suffix)


SHIFTS = (0.0, 0.01, -0.01)  # each seed's offset of every frame's KLD, the same for every model


def _runs(logs, seeds=1):
    """IB and plain DR(eye)VE trained on DR(eye)VE, each tested there and on BDD-A; MLNet trained and tested on
    BDD-A; DeepGaze II on DADA-2000 only. On DR(eye)VE IB is 0.3 below plain on every frame, on BDD-A 0.2 above
    plain and 0.1 below MLNet. `seeds` > 1: a folder per seed of each model (seed k's frames moved by SHIFTS[k])."""
    runs = []
    for s in range(seeds):
        base = 1.0 + WIGGLE + SHIFTS[s]
        seed = f"seed{s + 1}" if seeds > 1 else ""
        _run(logs / "ib" / seed, IB, "dreyeve", base)
        _run(logs / "ib" / seed, IB, "bdda", base + 0.5, suffix="bdda")
        _run(logs / "plain" / seed, PLAIN, "dreyeve", base + 0.3)
        _run(logs / "plain" / seed, PLAIN, "bdda", base + 0.3, suffix="bdda")
        _run(logs / "mlnet" / seed, MLNET, "bdda", base + 0.6)
        _run(logs / "deepgaze" / seed, "DeepGaze II", "dada", base)
        runs += [logs / r / seed for r in ("ib", "plain", "mlnet", "deepgaze")]
    return runs


def test_a_run_keeps_one_row_file_per_test_data_set(tmp_path):
    runs = _runs(tmp_path)
    assert [f.name for f in table1_row_files(runs[0])] == ["table1_row.csv", "table1_row.bdda.csv"]
    assert table1_row_files(tmp_path) == table1_row_files(runs[-1])  # a folder above: the newest run's rows
    assert [suffix_of_row(f) for f in table1_row_files(runs[0])] == [None, "bdda"]
    assert read_table1_row(runs[0] / "table1_row.bdda.csv")["dataset"] == "bdda"
    assert read_test_scores(runs[0], "bdda")["kld"].mean() == pytest.approx(1.5 + WIGGLE.mean())
    assert row_suffix("bdda+dada") == "bdda+dada" and row_suffix("my data/1") == "my_data_1"
    with pytest.raises(ValueError, match="needs a name"):
        row_suffix("")


def test_a_row_file_of_its_own_only_for_another_data_set_than_the_training_one():
    task = SaliencyTask(MeanMap(full_size=8))
    assert task.row_suffix("bdda") is None  # trained on an unknown data set (an older checkpoint): table1_row.csv
    task.trained_on = "dreyeve"
    assert task.row_suffix("dreyeve") is None and task.row_suffix("") is None
    assert task.row_suffix("bdda") == "bdda"
    checkpoint = {}
    task.on_save_checkpoint(checkpoint)
    fresh = SaliencyTask(MeanMap(full_size=8))
    fresh.on_load_checkpoint(checkpoint)
    assert fresh.trained_on == "dreyeve"


def test_the_reference_is_compared_only_on_the_same_test_data_set(tmp_path):
    table = table1.build(_runs(tmp_path, seeds=3))
    assert [(r["model"], r["dataset"]) for r in table.rows] == 3 * [
        (IB, "dreyeve"), (IB, "bdda"), (PLAIN, "dreyeve"), (PLAIN, "bdda"), (MLNET, "bdda"), ("DeepGaze II", "dada")]
    against = {(name, data): (cells, frames, paired)
               for (name, cells, frames, paired), data in zip(table.against, table.against_data, strict=True)}
    # DeepGaze II: no reference on DADA-2000, so no comparison (its driving against traffic frames still)
    assert list(against) == [(PLAIN, "dreyeve"), (PLAIN, "bdda"), (MLNET, "bdda")]
    assert all(frames == N and paired for _, frames, paired in against.values())
    cells = {key: value[0]["kld"] for key, value in against.items()}
    assert cells[(PLAIN, "dreyeve")].diff == pytest.approx(-0.3) and cells[(PLAIN, "dreyeve")].verdict == "supported"
    assert cells[(PLAIN, "bdda")].diff == pytest.approx(0.2) and cells[(PLAIN, "bdda")].verdict == "contradicted"
    assert cells[(MLNET, "bdda")].diff == pytest.approx(-0.1)
    assert cells[(MLNET, "bdda")].name == "D_KL all: against MLNet on bdda"
    assert table.driving_data == ["dreyeve", "bdda", "dreyeve", "bdda", "bdda", "dada"]

    text = table1.table1([str(r) for r in _runs(tmp_path / "again", seeds=3)], out=str(tmp_path / "t1.md"))
    lines = text.splitlines()
    assert lines[0].startswith("| Network | D_KL all") and lines[0].endswith("| driving frames | test data |")
    assert lines[3].startswith(f"| {IB} | 1.500 | ") and lines[3].endswith("| bdda |")
    assert any(line.startswith(f"| {PLAIN} | 20 | +0.200 [+0.1") and "] contradicted | " in line for line in lines)
    assert any(line.startswith(f"| {MLNET} | 20 | -0.100 [") and line.endswith("| bdda |") for line in lines)
    assert any(line.startswith("| DeepGaze II | 10 | 10 | ") and line.endswith("| dada |") for line in lines)
    with open(tmp_path / "t1.csv", newline="") as f:
        assert [r["dataset"] for r in csv.DictReader(f)] == 3 * ["dreyeve", "bdda", "dreyeve", "bdda", "bdda", "dada"]


def test_rows_that_name_no_data_set_read_as_before(tmp_path):
    """Rows written before the data-set column: one unnamed data set, `n/a` in the column, comparisons as before."""
    _run(tmp_path / "ib", IB, "", 1.0 + WIGGLE)
    _run(tmp_path / "plain", PLAIN, "", 1.3 + WIGGLE)
    (tmp_path / "old").mkdir()
    with open(tmp_path / "old" / "table1_row.csv", "w", newline="") as f:  # no dataset column at all
        f.write("model,kld,cc,kld_driving,cc_driving\nRMDN,1.0,0.6,0.9,0.6\n")
    table = table1.build([tmp_path / "ib", tmp_path / "plain", tmp_path / "old"])
    assert [r["dataset"] for r in table.rows] == ["", "", ""] and table.against_data == [""]
    assert table.against[0][1]["kld"].name == "D_KL all: against DR(eye)VE"
    text = table1.markdown(table)
    assert text.splitlines()[4].startswith("| RMDN | 1.000 | ") and text.splitlines()[4].endswith("| n/a |")


def test_the_claims_pool_every_data_set_then_speak_per_data_set(tmp_path):
    """IB 0.3 below plain DR(eye)VE's KLD on DR(eye)VE, 0.2 above it on BDD-A (the same CC everywhere): pooled,
    "IB best" is contradicted; on DR(eye)VE undecided (KLD supported, CC a tie), on BDD-A contradicted; DADA-2000
    has no IB run, so nothing is measured there."""
    from gazeattn.reports.report import gaze_claims

    rows = {c.claim: c.row() for c in gaze_claims(table1.build(_runs(tmp_path, seeds=3)))}
    assert list(rows) == ["IB best in Table I", "IB best in Table I on dreyeve", "IB best in Table I on bdda",
                          "IB best in Table I on dada", "driving frames easier than traffic frames",
                          *(f"driving frames easier than traffic frames on {d}" for d in ("dreyeve", "bdda", "dada"))]
    assert rows["IB best in Table I"][1] == "contradicted"
    assert "12 comparisons: 4 supported, 2 contradicted, 6 undecided" in rows["IB best in Table I"][2]
    assert "against DR(eye)VE on dreyeve, DR(eye)VE on bdda, MLNet on bdda:" in rows["IB best in Table I"][2]
    assert rows["IB best in Table I on dreyeve"][1] == "undecided at this size"
    assert "4 comparisons: 2 supported, 0 contradicted, 2 undecided" in rows["IB best in Table I on dreyeve"][2]
    assert rows["IB best in Table I on bdda"][1] == "contradicted"
    assert rows["IB best in Table I on dada"][1] == "not measured here"
    assert rows["driving frames easier than traffic frames on dada"][1] == "not measured here"
    # one data set: the two claims alone, as before
    _run(tmp_path / "one" / "ib", IB, "dreyeve", 1.0 + WIGGLE)
    _run(tmp_path / "one" / "plain", PLAIN, "dreyeve", 1.3 + WIGGLE)
    one = gaze_claims(table1.build([tmp_path / "one" / "ib", tmp_path / "one" / "plain"]))
    assert [c.claim for c in one] == ["IB best in Table I", "driving frames easier than traffic frames"]
