"""The paper-size pipeline runs as written on a researcher's data, and leaves that data as it was: a few synthetic
frames written in the real formats where the docs tell a user to put their own (`data/carla_gaze`,
`data/corl2017`, without gazeattn's marker: to gazeattn they are the user's), beside a DR(eye)VE-shaped folder and
a loose file; then the README's scaling-up commands one by one, then `configs/paper/pipeline.yaml` end to end in
the same folder, then `gazeattn clean`; every file under data/ byte-equal throughout. At the paper's image
and clip sizes (16-frame clips, 448/112 full and coarse, 200x88 agents). Only steps, frames, batches and
network widths (1/8: at the paper's widths this test took ~470 of its ~530 CPU seconds on a 2-core AMD EPYC)
are overridden, never a path: each stage must find what the one before it wrote, and the pipeline must find
(and finish, not redo) what the README's commands wrote: the same runs, sidecars and episodes in the same
places. Every model trains one step. The paper's widths are run by tests/test_gaze_models.py and
tests/test_cil_models.py (one clip, one frame)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import yaml
from config_helpers import ROOT
from test_ownership import user_files, users_data

from gazeattn.cli import main
from gazeattn.ownership import MARKER, clean
from gazeattn.runs import TABLE1_ROW, TABLE2_ROW

# a few frames of each kind: 4 gaze episodes of 30 frames (448x196), 5 CoRL2017 files of 3 frames
SYNTH = [
    "--recordings.frames", "30",
    "--recordings.sets", "[{prefix: Town01_s01, town: Town01, subject: s01, episodes: 2},"
                         " {prefix: Town01_val_s08, town: Town01, subject: s08, episodes: 1},"
                         " {prefix: Town01_test_s09, town: Town01, subject: s09, episodes: 1}]",
    "--cil.frames_per_file", "3", "--cil.chunk_files", "1",
    "--cil.train", "[{town: Town01, files: 2}, {town: Town01, files: 1}]",  # the last: the agents' validation
    "--cil.val", "[{town: Town01, files: 1}, {town: Town02, files: 1}]",
]  # fmt: skip
STEPS = ["--trainer.max_steps", "1", "--trainer.val_check_interval", "1", "--trainer.limit_val_batches", "1",
         "--trainer.num_sanity_val_steps", "0", "--trainer.limit_test_batches", "1",
         "--trainer.enable_progress_bar", "false"]  # fmt: skip
NARROW = ["--model.init_args.model.init_args.width", "0.125"]  # every network at 1/8 of the paper's widths
# no loader worker processes: starting them was ~45% of a one-step fit and test here (agents stage 24 -> 14 s);
# the workers are tested by tests/test_workers.py and the kill-anywhere test
INLINE = ["--data.init_args.num_workers", "0"]
# batches of 2: torch computes a narrow 3D convolution of one clip in its slow_conv3d, 5-10x slower than oneDNN
GAZE = [*STEPS, "--data.init_args.batch_size", "2", *INLINE, *NARROW]
AGENTS = [*STEPS, "--data.init_args.batch_size", "2", "--data.init_args.val_files", "1", *INLINE, *NARROW]
PREDICT = ["--data.init_args.batch_size", "4", "--trainer.enable_progress_bar", "false", *INLINE, *NARROW]
REPORT = ["--mask_frame", "3"]  # the frame of Figure 4: the tiny SeqVal has 6
# one short episode per agent, cut after 1 step (the paper-size gaze model online is seconds a step on a CPU)
DRIVE = ["--tasks", "[straight]", "--conditions", "[training]", "--episodes", "1", "--max_steps", "1"]
OVERRIDES = {"gaze_branches": GAZE, "gaze_fusion": GAZE, "gaze_intention": GAZE,
             "gaze_baselines": GAZE[:-len(NARROW)], "attention": PREDICT, "agents": AGENTS, "drive": DRIVE,
             # NoCrash's drive keeps its task (navigation_dynamic); a few of its dense traffic's cars and people
             "drive_nocrash": [*DRIVE[2:], "--population", "{Town01: [4, 4], Town02: [4, 4]}"],
             "attribution": ["--steps", "4"], "report": REPORT,
             # the mean map has no width: its stage's other runs get theirs by their labels
             **{f"gaze_baselines model={m}": NARROW for m in ("mlnet", "rmdn", "deepgaze")}}
SEEDS = (1,)  # the pipeline's agents' seeds in this test (the paper's three: configs/paper/pipeline.yaml)
pytestmark = pytest.mark.xdist_group("paper_pipeline")  # one worker: the pipeline continues the README's folder
GAZE_RUNS = ("rgb_branch", "flow_branch", "fusion", "intention", "mean_map", "mlnet", "rmdn", "deepgaze")


def readme_commands() -> list[str]:
    """The shell commands of the README's block that says this test runs it."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("<!-- the commands below run as written in tests/test_paper_pipeline.py -->"):]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return [line for line in block.replace("\\\n", " ").splitlines() if line.startswith("gazeattn ")]


def write_users_data(workspace: Path) -> None:
    """The researcher's data where the docs say to put it: CARLA gaze recordings in data/carla_gaze, the CoRL2017
    set in data/corl2017 (here written by the synthetic world, then unmarked: not gazeattn's any more), a
    DR(eye)VE-shaped folder and a loose file."""
    users_data(workspace / "data")
    for name in ("SeqTrain", "SeqVal"):  # users_data's CoRL2017-shaped stand-in makes way for readable files
        (workspace / "data" / "corl2017" / name / "data_03663.h5").unlink()
    assert main(["synth", "--config", "configs/paper/synth.yaml", "--out", "data/carla_gaze", *SYNTH]) == 0
    for name in ("SeqTrain", "SeqVal"):
        (workspace / "data/carla_gaze/corl2017" / name).rename(workspace / "data/corl2017" / name)
    (workspace / "data/carla_gaze/corl2017").rmdir()
    (workspace / "data/carla_gaze" / MARKER).unlink()


@pytest.fixture(scope="module")
def readme_run(tmp_path_factory):
    """An empty folder with the repository's configs (read-only use) where the commands expect them and the
    user's data in data/, after the README's scaling-up commands ran in it one by one: (the folder, each command
    with its exit code, the user's files' digests before)."""
    workspace = tmp_path_factory.mktemp("paper")
    (workspace / "configs").symlink_to(ROOT / "configs", target_is_directory=True)
    codes = []
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(workspace)
        write_users_data(workspace)
        before = user_files(workspace / "data")
        for command in readme_commands():
            argv = shlex.split(command)[1:]
            extra = {"predict": PREDICT, "drive": DRIVE}.get(argv[0], [])
            if argv[0] in ("fit", "test"):
                extra = AGENTS if "configs/trainer/agent.yaml" in argv else GAZE
            codes.append((command, main([*argv, *extra])))
            if codes[-1][1]:
                break
    return workspace, codes, before


def test_the_readme_scaling_up_commands_run_as_written(readme_run, monkeypatch):
    workspace, codes, before = readme_run
    monkeypatch.chdir(workspace)
    assert len(codes) == len(readme_commands()) >= 8
    assert [c for c, code in codes if code] == []
    logs = workspace / "lightning_logs" / "paper"
    assert (logs / "gaze" / "intention" / TABLE1_ROW).is_file()
    assert (logs / "agents" / "dual" / "seed1" / TABLE2_ROW).is_file()
    table2 = Path("reports/paper/table2.md").read_text()
    assert "| dual | 1 |" in table2 and "| blind_mean | 1 |" in table2  # one seed, against the image-blind floor
    table3 = Path("reports/paper/table3.md").read_text()
    assert "| expert | 1 | 1 |" in table3 and "| dual | 1 | 1 |" in table3 and "| blind | 1 | 1 |" in table3
    assert user_files(workspace / "data") == before  # the user's data sets, byte for byte
    assert (workspace / "cache/paper/gaze_cache/index.json").is_file()


def test_the_paper_pipeline_runs_as_written(readme_run, monkeypatch):
    workspace, _, before = readme_run
    monkeypatch.chdir(workspace)
    # as written but for its seeds: one of the paper's three (each more adds a sixth of this test's time and
    # nothing the first does not: the report's aggregation over seeds is tests/test_report.py's)
    config = yaml.safe_load((ROOT / "configs/paper/pipeline.yaml").read_text())
    agents = next(s for s in config["stages"] if s["name"] == "agents")
    assert agents["foreach"]["seed"] == [1, 2, 3]
    agents["foreach"]["seed"] = list(SEEDS)
    (workspace / "paper_pipeline.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    (workspace / "report_seeds.yaml").write_text(yaml.safe_dump({"seeds": list(SEEDS)}))  # seeds: positional
    overrides = yaml.safe_dump({**OVERRIDES, "report": [*REPORT, "--config", "report_seeds.yaml"]},
                               default_flow_style=True, width=10_000)
    assert main(["demo", "--config", "paper_pipeline.yaml", "--overrides", overrides]) == 0
    logs = workspace / "lightning_logs" / "paper"
    for run in GAZE_RUNS:
        assert (logs / "gaze" / run / TABLE1_ROW).is_file(), run  # each tested run's row in its own folder
    assert sorted(p.parent.relative_to(logs).as_posix() for p in logs.glob("agents/*/*/" + TABLE2_ROW)) == [
        f"agents/{a}/seed{s}" for a in ("baseline", "dual", "dual_raw", "hard", "raw", "soft") for s in SEEDS]
    attention = workspace / "cache" / "paper" / "attention"  # beside the CoRL2017 copy, never in it
    assert len(list(attention.glob("Seq*/data_*.h5"))) == 5  # SeqTrain 2 + 1 held out, SeqVal 2
    report = (workspace / "reports" / "paper" / "report.md").read_text()
    assert "Intention-Branched DR(eye)VE" in report and "| dual | 1 |" in report
    assert "## Table III" in report and "| expert | 1 | 1 |" in report and "| dual_raw | 1 | 1 |" in report
    nocrash = (workspace / "reports" / "paper" / "table3_nocrash.md").read_text()
    assert "navigation_dynamic / training" in nocrash and "| expert | 1 | 1 |" in nocrash
    assert "## Where the agents look" in report and "| dual_raw | 1 | 6 |" in report  # 1 seed, SeqVal's 6 frames
    assert user_files(workspace / "data") == before
    assert not list((workspace / "data").rglob(MARKER)) and not list((workspace / "data").rglob("*.lock"))
    clean()  # make clean: everything gazeattn made goes, but the gaze cache of the user's data (kept by default)
    assert user_files(workspace / "data") == before
    assert not (workspace / "lightning_logs").exists() and not (workspace / "reports").exists()
    assert sorted(p.name for p in (workspace / "cache" / "paper").iterdir()) == [MARKER, "gaze_cache"]
