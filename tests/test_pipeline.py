"""gazeattn.pipeline: stage expansion, placeholders, what a fit stage runs, skipping, resuming, overrides."""

from __future__ import annotations

import re

import pytest
from config_helpers import ROOT

from gazeattn.errors import GazeattnError
from gazeattn.pipeline import Pipeline, Stage, demo, widen_target
from gazeattn.runs import DONE


class Recorder:
    """A stand-in for the `gazeattn` command: records each argv; `fit` writes a checkpoint into its run folder."""

    def __init__(self, logs, fail: str | None = None):
        self.logs, self.fail, self.calls = logs, fail, []

    def __call__(self, argv: list[str]) -> int:
        self.calls.append(argv)
        if argv[0] == self.fail:
            return 1
        if argv[0] == "fit":
            run = argv[argv.index("--trainer.logger.init_args.version") + 1]
            (self.logs / run / "checkpoints").mkdir(parents=True, exist_ok=True)
            (self.logs / run / "checkpoints" / "last.ckpt").write_text("weights")
        return 0


def _pipeline(tmp_path, **kwargs):
    logs = tmp_path / "logs"
    rec = Recorder(logs)
    return Pipeline(logs, {"logs": str(logs), "data": "D", "report": "R"}, cli=rec, **kwargs), rec


def test_foreach_is_a_product_and_zip_pairs_the_lists(tmp_path):
    pipe, _ = _pipeline(tmp_path)
    product = pipe.expand(Stage("s", run="x", foreach={"a": [1, 2], "b": ["p", "q"]}))
    assert product == [{"a": 1, "b": "p"}, {"a": 1, "b": "q"}, {"a": 2, "b": "p"}, {"a": 2, "b": "q"}]
    zipped = pipe.expand(Stage("s", run="x", foreach={"a": [1, 2], "b": ["p", "q"]}, zip=True))
    assert zipped == [{"a": 1, "b": "p"}, {"a": 2, "b": "q"}]
    assert pipe.expand(Stage("s", run="x")) == [{}]
    with pytest.raises(GazeattnError, match="zip needs foreach lists of one length"):
        pipe.expand(Stage("s", run="x", foreach={"a": [1, 2], "b": ["p"]}, zip=True))


def test_placeholders_fill_roots_values_and_checkpoints(tmp_path):
    pipe, _ = _pipeline(tmp_path)
    ckpts = tmp_path / "logs" / "gaze" / "rgb" / "checkpoints"
    ckpts.mkdir(parents=True)
    (ckpts / "last.ckpt").write_text("")
    assert pipe.fill("{data}/x/{branch}", {"branch": "rgb"}) == "D/x/rgb"
    assert pipe.fill("{ckpt:gaze/rgb}", {}) == str(ckpts / "last.ckpt")
    (ckpts / "epoch=0-step=4.ckpt").write_text("")  # the kept (best) checkpoint wins over last.ckpt
    assert pipe.fill("{ckpt:gaze/rgb}", {}) == str(ckpts / "epoch=0-step=4.ckpt")


def test_a_fit_stage_fits_with_its_configs_in_order_then_tests_and_marks_the_run(tmp_path):
    pipe, rec = _pipeline(tmp_path)
    stage = Stage("agents", fit=["t.yaml", "a/{agent}.yaml", "size.yaml"], run_name="agents/{agent}",
                  args=["--data.init_args.root", "{data}/corl"], foreach={"agent": ["raw"]})
    pipe.run_stage(stage)
    fit, test = rec.calls
    assert fit[:7] == ["fit", "--config", "t.yaml", "--config", "a/raw.yaml", "--config", "size.yaml"]
    assert fit[fit.index("--trainer.logger.init_args.save_dir") + 1] == str(tmp_path)
    assert fit[fit.index("--trainer.logger.init_args.name") + 1] == "logs"
    assert fit[-2:] == ["--data.init_args.root", "D/corl"]
    run = tmp_path / "logs" / "agents" / "raw"
    assert test[0] == "test" and test[-2:] == ["--ckpt_path", str(run / "checkpoints" / "last.ckpt")]
    assert (run / DONE).read_text() == f"{run / 'checkpoints' / 'last.ckpt'}\n"
    pipe.run_stage(stage)  # complete: skipped
    assert len(rec.calls) == 2


def test_a_killed_fit_resumes_from_its_last_checkpoint(tmp_path):
    pipe, rec = _pipeline(tmp_path)
    (tmp_path / "logs" / "r" / "checkpoints").mkdir(parents=True)
    (tmp_path / "logs" / "r" / "checkpoints" / "last.ckpt").write_text("half")  # no .done: killed mid-fit
    pipe.run_stage(Stage("r", fit="c.yaml", test=False))
    assert rec.calls[0][-2:] == ["--ckpt_path", "last"]
    assert (tmp_path / "logs" / "r" / DONE).is_file()


def test_a_command_stage_is_skipped_once_it_ended_well_and_its_outputs_exist(tmp_path):
    pipe, rec = _pipeline(tmp_path)
    stage = Stage("synth", run="synth --out {data}", done=[str(tmp_path / "out")])
    (tmp_path / "out").mkdir()  # a killed synth leaves its folders: they alone do not make it complete
    pipe.run_stage(stage)
    assert rec.calls == [["synth", "--out", "D"]]
    assert (tmp_path / "logs" / "pipeline" / "synth.done").read_text() == "gazeattn synth --out D\n"
    pipe.run_stage(stage)
    assert len(rec.calls) == 1
    (tmp_path / "out").rmdir()  # outputs removed since: run again
    pipe.run_stage(stage)
    assert len(rec.calls) == 2
    each = Stage("drive", run="drive {a}", foreach={"a": ["x/*", "y"]})
    assert [pipe.marker(j).name for j in pipe.jobs([each])] == ["drive_x-.done", "drive_y.done"]


def test_a_failed_command_writes_no_marker(tmp_path):
    logs = tmp_path / "logs"
    pipe = Pipeline(logs, {"logs": str(logs), "data": "D", "report": "R"}, cli=lambda argv: 1)
    with pytest.raises(GazeattnError):
        pipe.run_stage(Stage("synth", run="synth"))
    assert not (logs / "pipeline" / "synth.done").exists()


def test_sweep_removes_the_temporaries_of_dead_processes_only(tmp_path):
    import os
    import subprocess
    import time
    from pathlib import Path

    from gazeattn.pipeline import sweep_temporaries

    dead = subprocess.Popen(["true"])
    dead.wait()
    zombie = subprocess.Popen(["true"])  # ended, not yet reaped: a killed job whose parents died too, before init
    while Path(f"/proc/{zombie.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":  # reaps it
        time.sleep(0.01)
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / f".fig7.png.{zombie.pid}.tmp").write_text("")
    (tmp_path / "a" / f".table.md.{dead.pid}.tmp").mkdir()  # a folder written atomically
    (tmp_path / "a" / f".table.md.{dead.pid}.tmp" / "part").write_text("x")
    (tmp_path / "a" / f".row.csv.{dead.pid}.tmp").write_text("x")
    (tmp_path / "a" / f".expert.mp4.{dead.pid}.tmp.mp4").write_text("x")  # atomic_path(suffix=".mp4")'s
    mine = tmp_path / "a" / f".row.csv.{os.getpid()}.tmp"  # a live writer's
    mine.write_text("x")
    (tmp_path / "a" / "row.csv.1.tmp").write_text("not ours: no leading dot")
    removed = sweep_temporaries([tmp_path, tmp_path / "missing"])
    assert sorted(p.name for p in removed) == sorted([f".row.csv.{dead.pid}.tmp", f".table.md.{dead.pid}.tmp",
                                                      f".expert.mp4.{dead.pid}.tmp.mp4", f".fig7.png.{zombie.pid}.tmp"])
    zombie.wait()
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == sorted([mine.name, "row.csv.1.tmp"])


def test_overrides_are_appended_to_the_named_stage_alone(tmp_path):
    pipe, rec = _pipeline(tmp_path, overrides={"synth": ["--frames", "3"], "fit": ["--trainer.max_steps", "1"]})
    pipe.run_stage(Stage("synth", run="synth --out {data}"))
    pipe.run_stage(Stage("fit", fit="c.yaml", test=False))
    pipe.run_stage(Stage("other", run="report"))
    assert rec.calls[0] == ["synth", "--out", "D", "--frames", "3"]
    assert rec.calls[1][-2:] == ["--trainer.max_steps", "1"]
    assert rec.calls[2] == ["report"]


def test_an_override_by_label_reaches_that_run_alone_after_its_stages(tmp_path):
    pipe, rec = _pipeline(tmp_path, overrides={"fit": ["--a"], "fit m=y": ["--b", "{m}"]})
    pipe.run_stage(Stage("fit", fit="c.yaml", test=False, run_name="r/{m}", foreach={"m": ["x", "y"]}))
    assert rec.calls[0][-1] == "--a" and rec.calls[1][-3:] == ["--a", "--b", "{m}"]  # given as written


def test_an_override_label_no_run_has_is_refused(tmp_path):
    stages = [Stage("fit", fit="c.yaml", run_name="r/{m}", foreach={"m": ["x", "y"]})]
    with pytest.raises(GazeattnError, match="no run is labelled 'fit m=z'; runs: fit m=x, fit m=y"):
        demo(stages, logs=str(tmp_path / "l"), report=str(tmp_path / "r"), data=str(tmp_path / "d"),
             overrides={"fit m=z": ["--x"]})


def test_a_failing_command_stops_the_pipeline_with_its_command_line(tmp_path):
    logs = tmp_path / "logs"
    pipe = Pipeline(logs, {"logs": str(logs), "data": "D", "report": "R"}, cli=Recorder(logs, fail="synth"))
    with pytest.raises(GazeattnError, match=r"stage command failed \(exit 1\): gazeattn synth --out D"):
        pipe.run_stage(Stage("synth", run="synth --out {data}"))


def test_unknown_stage_names_are_refused(tmp_path):
    stages = [Stage("synth", run="synth")]
    with pytest.raises(GazeattnError, match="unknown stage 'agents'; stages: synth"):
        demo(stages, logs=str(tmp_path / "l"), only=["agents"])
    with pytest.raises(GazeattnError, match="unknown stage 'agentz'"):
        demo(stages, logs=str(tmp_path / "l"), overrides={"agentz": ["--x"]})


@pytest.mark.parametrize("times", ["sub/times.md", "../times.md", "times.txt"])
def test_a_times_file_that_is_not_a_markdown_name_under_the_pipeline_folder_is_refused(tmp_path, times):
    with pytest.raises(GazeattnError, match=f"times: expected a file name ending .md, got '{re.escape(times)}'"):
        demo([Stage("synth", run="synth")], logs=str(tmp_path / "l"), times=times)
    assert not (tmp_path / "l").exists()


def test_side_by_side_runs_share_the_cores_and_a_run_all_wait_for_gets_them_all(tmp_path, monkeypatch, capsys):
    """Two jobs on two cores: synth and prepare (everything waits for them) get both, the two runs of a stage
    one each; a stage starts only after those it waits for."""
    import gazeattn.pipeline as pipeline_module

    monkeypatch.setattr(pipeline_module, "core_sets", lambda n: [[0], [1]])
    pipe, _ = _pipeline(tmp_path)
    order = []
    monkeypatch.setattr(pipe, "run_job", lambda job: order.append(job.label) or "done")
    stages = [Stage("synth", run="a"), Stage("prepare", run="b", after=["synth"]),
              Stage("fit", run="c", after=["prepare"], foreach={"k": [1, 2]}), Stage("report", run="d")]
    pipe.run(pipe.jobs(stages), parallel=2)
    out = capsys.readouterr().out
    assert order[:2] == ["synth", "prepare"] and sorted(order[2:4]) == ["fit k=1", "fit k=2"] and order[4] == "report"
    assert "synth: running on cores 0,1" in out and "prepare: running on cores 0,1" in out
    assert "fit k=1: running on cores 0," in out and "fit k=2: running on cores 1," in out
    assert "5/5 runs finished, 0 running, 0 waiting" in out


def test_stage_times_count_side_by_side_runs_once_and_skipped_runs_not_at_all(tmp_path):
    from gazeattn.pipeline import stage_times, write_times

    pipe, _ = _pipeline(tmp_path)
    jobs = pipe.jobs([Stage("synth", run="a"), Stage("fit", run="b", foreach={"k": [1, 2, 3]}),
                      Stage("slurm", run="c")])
    spans = [(0.0, 10.0, 4.0), (10.0, 30.0, 15.0), (12.0, 40.0, 25.0), (None, None, 0.0), (40.0, 41.0, None)]
    for job, (start, end, cpu) in zip(jobs, spans, strict=True):
        job.start, job.end, job.cpu = start, end, cpu
    rows = stage_times(jobs)
    assert rows == [
        {"stage": "synth", "runs": 1, "ran": 1, "wall_s": 10.0, "cpu_s": 4.0},
        {"stage": "fit", "runs": 3, "ran": 2, "wall_s": 30.0, "cpu_s": 40.0},  # 10..40 side by side; k=3 skipped
        {"stage": "slurm", "runs": 1, "ran": 1, "wall_s": 1.0, "cpu_s": None},  # a cluster job's CPU is unknown
    ]
    text = write_times(rows, tmp_path / "times.md", total=41.0)
    assert text == (tmp_path / "times.md").read_text()
    assert "| fit | 3 | 2 | 30 | 40 |" in text and "| slurm | 1 | 1 | 1 | n/a |" in text
    assert text.endswith("| all | 5 | 4 | 41 | n/a |\n")


def test_a_run_in_this_process_and_a_job_process_report_their_cpu_time(tmp_path, capsys):
    """In this process: the process's CPU time over the run; a job of its own: the CPU time its process reports."""
    import time as time_module

    def busy(argv):
        end = time_module.process_time() + 0.3
        while time_module.process_time() < end:
            pass
        return 0

    logs = tmp_path / "logs"
    pipe = Pipeline(logs, {"logs": str(logs), "data": "D", "report": "R"}, cli=busy)
    (job,) = pipe.jobs([Stage("spin", run="x")])
    pipe._report(job, lambda: pipe.run_job(job))
    assert job.cpu >= 0.3 and job.wall >= 0.3
    (job,) = pipe.jobs([Stage("spin", run="x")])
    job.cpus = [0]
    synth = ["synth", "--config", str(ROOT / "configs/demo/synth.yaml"), "--out", str(tmp_path / "out"),
             "--recordings.frames", "40", "--recordings.sets", "[{prefix: Town01_s01, town: Town01, subject: s01, episodes: 1}]",
             "--cil.frames_per_file", "8", "--cil.chunk_files", "1", "--cil.train", "[{town: Town01, files: 1}]",
             "--cil.val", "[{town: Town01, files: 1}]", "--workers", "1"]  # fmt: skip
    before = time_module.process_time()
    pipe._report(job, lambda: (pipe.call(synth, job), "done")[1])  # a real `gazeattn` job process, forked
    assert time_module.process_time() - before < 0.2  # this process only waited
    assert job.cpu > 0.3 and "CPU s" in capsys.readouterr().out  # rendering 56 frames takes that, in the job


def _study_jobs(tmp_path) -> dict[str, object]:
    """The study's shape: synth, prepare, the intention fit and a baseline after prepare, the attention maps after
    the intention fit, agents (foreach) after the maps, a table after the baseline only, the report after all."""
    stages = [Stage("synth", run="s"), Stage("prepare", run="p", after=["synth"]),
              Stage("intention", fit="f.yaml", after=["prepare"]), Stage("rmdn", fit="r.yaml", after=["prepare"]),
              Stage("attention", run="a", after=["intention"]),
              Stage("agents", fit="g.yaml", run_name="agents/{seed}", after=["attention"], foreach={"seed": [1, 2]}),
              Stage("table", run="t", after=["rmdn"]), Stage("report", run="r")]
    pipe = Pipeline(tmp_path, {"logs": str(tmp_path), "data": "D", "report": "R"}, cli=lambda argv: 0)
    jobs = {job.label: job for job in pipe.jobs(stages)}
    for job in jobs.values():
        job.cpus = [0]
    return jobs


def test_idle_cores_go_to_the_run_everything_else_waits_for(tmp_path):
    j = _study_jobs(tmp_path)
    agents, report, table = [j["agents seed=1"], j["agents seed=2"]], j["report"], j["table"]
    # the baseline ended: everything left waits for the maps (the agents directly, the report through them)
    assert widen_target([j["attention"]], [*agents, report]) is j["attention"]
    # the baseline still runs and a table waits for it alone: the maps are not what everything waits for
    assert widen_target([j["rmdn"], j["attention"]], [*agents, table, report]) is None
    assert widen_target([j["rmdn"], j["attention"]], [*agents, report]) is j["attention"]  # rmdn: the report only
    # the synth, which everything waits for through prepare
    rest = [job for label, job in j.items() if label != "synth"]
    assert widen_target([j["synth"]], rest) is j["synth"]
    # the last agent run of all, nothing waiting: it takes the cores
    assert widen_target([agents[1]], []) is agents[1]
    agents[1].cpus = None  # a cluster job: its cores are not ours
    assert widen_target([agents[1]], []) is None


def test_a_job_widened_before_its_process_starts_takes_the_cores_when_it_does(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr("gazeattn.pipeline.widen_affinity", lambda pid, cpus: calls.append((pid, cpus)))
    job = _study_jobs(tmp_path)["attention"]
    job.widen([1])
    assert job.cpus == [0, 1] and calls == []  # no process yet
    job.started(4321)
    assert calls == [(4321, [0, 1])]
    job.widen([3])
    assert job.cpus == [0, 1, 3] and calls[-1] == (4321, [0, 1, 3])
