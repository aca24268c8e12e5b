"""Every config file parses, as the pipelines compose it; each stage reads and writes under its pipeline's roots,
run alone (the configs' own paths) as through the pipeline (the roots it hands over)."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest
import yaml
from config_helpers import ROOT, pipeline_stages

from gazeattn.cli import main
from gazeattn.data.prepare import assign_splits
from gazeattn.pipeline import Pipeline

# the synthetic world's pipelines (demo, paper, study and the study's seeds) and the real data sets'
# (configs/datasets/<name>)
PIPELINES = tuple(sorted(p.relative_to(ROOT).as_posix()
                         for pattern in ("*/pipeline.yaml", "study/seeds.yaml", "study/methods.yaml",
                                         "datasets/*/pipeline.yaml")
                         for p in (ROOT / "configs").glob(pattern)))
DATASETS = ("bdda", "dada", "dreyevr", "dreyeve")
SIZE = "train_files"  # the study's training-set size: a foreach value the pipeline hands as an argument
ARM = "arm"  # the confounded world's arm (clean, previous, random): its data and runs are in a folder of its own


def _name(pipeline: str) -> str:
    """A pipeline's name in test ids: its folder (configs/study/pipeline.yaml: study; configs/study/seeds.yaml:
    study/seeds)."""
    path = Path(pipeline)
    return path.parent.name if path.name == "pipeline.yaml" else f"{path.parent.name}/{path.stem}"


def _arm_roots(roots: dict[str, str], extra: dict) -> dict[str, str]:
    """A confounded-world arm's roots: its data, runs and report each in the arm's folder of the pipeline's."""
    arm = extra.get(ARM)
    return {k: str(Path(v, arm)) if arm and k in ("data", "logs", "report") else v for k, v in roots.items()}


def _roots(pipeline: str) -> dict[str, str]:
    """The pipeline's output roots and its inputs (the user's data sets), as its stages' placeholders."""
    config = yaml.safe_load((ROOT / pipeline).read_text())
    return {**config.get("inputs", {}), **{k: config[k] for k in ("logs", "report", "data")}}


def _corl2017(roots: dict[str, str]) -> Path:
    """Where a pipeline's CoRL2017 data set is: the user's (an input), or the synthetic world's under its data."""
    return Path(roots["corl2017"]) if "corl2017" in roots else Path(roots["data"], "corl2017")


def _attention(roots: dict[str, str]) -> Path:
    """Where a pipeline's attention maps go: beside the user's CoRL2017 copy, or in the synthetic one."""
    return Path(roots["data"], "attention") if "corl2017" in roots else _corl2017(roots) / "attention"


def _expanded(pipeline: str):
    """(stage, foreach values, Pipeline) of every run of a pipeline (agents: one seed each, and of the study's sizes
    the first: the others differ only in the size they are handed)."""
    roots = _roots(pipeline)
    expander = Pipeline(Path(roots["logs"]), roots, cli=lambda argv: 0)
    for stage in pipeline_stages(pipeline):
        for extra in expander.expand(stage):
            if extra.get("seed", 1) == 1 and extra.get(SIZE) in (None, stage.foreach.get(SIZE, [None])[0]):
                yield stage, extra, expander


def _printed(argv: list[str], capsys) -> dict:
    capsys.readouterr()
    with pytest.raises(SystemExit) as done:
        main([*argv, "--print_config"])
    assert done.value.code == 0, capsys.readouterr().err
    return yaml.safe_load(capsys.readouterr().out)


def _fit_cases():
    for pipeline in PIPELINES:
        for stage, extra, expander in _expanded(pipeline):
            if stage.fit is not None:
                run = expander.fill(stage.run_name or stage.name, extra)
                yield pytest.param(pipeline, stage, extra, id=f"{_name(pipeline)}:{run}")


@pytest.mark.parametrize(("pipeline", "stage", "extra"), list(_fit_cases()))
def test_fit_stage_configs_parse_and_use_the_pipeline_roots(pipeline, stage, extra, capsys):
    expander = Pipeline(Path(_roots(pipeline)["logs"]), _roots(pipeline), cli=lambda argv: 0)
    roots = _arm_roots(_roots(pipeline), extra)
    run = expander.fill(stage.run_name or stage.name, extra)
    configs = [arg for path in stage.configs() for arg in ("--config", str(ROOT / expander.fill(path, extra)))]
    handed = [expander.fill(a, extra) for a in stage.args]
    alone, piped = _printed(["fit", *configs], capsys), _printed(["fit", *configs, *handed], capsys)
    size = extra.get(SIZE)
    if size is not None:  # one overlay for every size: the size is the one argument the configs cannot hold
        assert alone["data"]["init_args"][SIZE] is None and piped["data"]["init_args"][SIZE] == size
        alone["data"]["init_args"][SIZE] = size
    arm = extra.get(ARM, "")
    assert alone == piped  # the configs' own paths are the pipeline's: nothing points elsewhere
    logger = alone["trainer"]["logger"]["init_args"]
    assert Path(logger["save_dir"], logger["name"]) == Path(roots["logs"])
    # run alone, a fit lands in the run folder the pipeline gives it (a size's runs: in the size's folder, given
    # as the seeds' folders are, --trainer.logger.init_args.version)
    version = logger["version"].replace("{seed}", str(alone["seed_everything"]))  # agents: seed{seed}
    assert version == (run if size is None else run.replace(f"files{size}/", "")).removeprefix(f"{arm}/")
    data = alone["data"]["init_args"]
    if "cache" in data:
        assert Path(data["cache"]) == Path(roots["data"], "gaze_cache")
    else:
        assert Path(data["root"]) == _corl2017(roots)
        assert Path(data["attention_root"] or Path(data["root"], "attention")) == _attention(roots)
    checkpoints = alone["model"]["init_args"]["model"]["init_args"].get("checkpoints") or {}
    for domain, path in checkpoints.items():  # branch checkpoints name the branch runs of the same pipeline
        assert Path(path) == Path(roots["logs"], "gaze", f"{domain}_branch")
    if Path(pipeline).parent.name in DATASETS:  # a real data set's models: at the paper's sizes
        net = alone["model"]["init_args"]["model"]["init_args"]
        paper = {"frames": 16, "full_size": 448, "coarse_size": 112, "crop_size": 112, "width": 1.0}
        assert {k: net[k] for k in paper if k in net} == {k: v for k, v in paper.items() if k in net}
        steps = 1 if alone["model"]["init_args"]["model"]["class_path"].endswith("MeanMap") else 100000
        assert alone["trainer"]["max_steps"] == steps and data["clip_length"] == 16 and data["batch_size"] == 16


def _agent_runs(logs: Path, extra: dict) -> str:
    """The drive stage's glob of agent runs: every run, or (the study) those of one training-set size."""
    return f"{logs}/agents/" + (f"files{extra[SIZE]}/" if SIZE in extra else "") + "*/seed*"


def _run_cases():
    for pipeline in PIPELINES:
        for stage, extra, expander in _expanded(pipeline):
            if stage.run is not None:
                yield pytest.param(pipeline, expander.fill(stage.run, extra), extra,
                                   id=f"{_name(pipeline)}:{stage.name}")


@pytest.mark.parametrize(("pipeline", "command", "extra"), list(_run_cases()))
def test_command_stage_configs_parse_and_use_the_pipeline_roots(pipeline, command, extra, capsys):
    roots = _arm_roots(_roots(pipeline), extra)
    argv = shlex.split(command)
    argv = [str(ROOT / a) if a.startswith("configs/") else a for a in argv]
    configs = [argv[i + 1] for i, a in enumerate(argv) if a == "--config"]
    alone = _printed([argv[0], *(x for c in configs for x in ("--config", c))], capsys)
    piped = _printed(argv, capsys)
    assert alone == piped  # the stage's own config already says what the pipeline hands it
    data, logs = Path(roots["data"]), Path(roots["logs"])
    inputs = [Path(v) for k, v in roots.items() if k not in ("logs", "report", "data", "corl2017")]
    if argv[0] == "synth":
        assert Path(alone["out"]) == data
    elif argv[0] == "prepare":  # the gaze data: the user's (an input) or the synthetic world's
        assert (Path(alone["root"]), Path(alone["cache"])) == ((inputs or [data])[0], data / "gaze_cache")
    elif argv[0] == "predict":
        assert Path(alone["model"]["init_args"]["checkpoint"]) == logs / "gaze" / "intention"
        assert Path(alone["data"]["init_args"]["root"]) == _corl2017(roots)
        assert Path(alone["data"]["init_args"]["cache"]) == data / "gaze_cache"
        given = alone["data"]["init_args"]["attention_root"]
        assert Path(given or Path(alone["data"]["init_args"]["root"], "attention")) == _attention(roots)
    elif argv[0] == "drive":  # the drive, the paper's NoCrash-style one beside it, or the study's seeds' drive
        drives = (logs / "drive", logs / "drive_nocrash", logs / "drive_seeds", logs / "drive_methods")
        assert Path(alone["out"]) in drives and Path(alone["corl2017"]) == _corl2017(roots)
        assert Path(alone["gaze"]) == logs / "gaze" / "intention"
        assert _agent_runs(logs, extra) in alone["agents"]
    elif argv[0] == "table3":
        assert [Path(p) for p in alone["episodes"]] in ([logs / "drive"], [logs / "drive_nocrash"])
        assert Path(alone["out"]).parent == Path(roots["report"])
    elif argv[0] == "table1":  # a real data set's Table I: its fused and intention-branched runs
        assert [Path(p) for p in alone["runs"]] == [logs / "gaze" / m for m in ("mean_map", "deepgaze", "mlnet", "rmdn",
                                                                                "fusion", "intention")]
        assert Path(alone["out"]).parent == Path(roots["report"])
    elif argv[0] == "attribution":  # the agents of the pipeline's logs (the study: of its largest size)
        assert alone["runs"] == [_agent_runs(logs, extra)]
        assert Path(alone["out"]) == Path(roots["report"]) / "attribution"
    elif argv[0] in ("report", "study-report"):
        assert (Path(alone["logs"]), Path(alone["out"])) == (logs, Path(roots["report"]))
        assert Path(alone["cil_root"]) == _corl2017(roots)
        if "attention_root" in alone:
            assert Path(alone["attention_root"] or _corl2017(roots) / "attention") == _attention(roots)
    else:
        raise AssertionError(f"unexpected stage command {argv[0]!r}")


def test_every_config_file_is_used_by_a_pipeline():
    """No YAML under configs/ is left out of the parsing above (a file nobody runs drifts unseen)."""
    used = {ROOT / p for p in PIPELINES}
    for pipeline in PIPELINES:
        for stage, extra, expander in _expanded(pipeline):
            used |= {ROOT / expander.fill(p, extra) for p in stage.configs()}
            if stage.run is not None:
                argv = shlex.split(expander.fill(stage.run, extra))
                used |= {ROOT / argv[i + 1] for i, a in enumerate(argv) if a == "--config"}
    for overlay in (ROOT / "configs").rglob("*.yaml"):  # pipeline overlays (configs/paper/synthetic.yaml)
        config = yaml.safe_load(overlay.read_text())
        if isinstance(config, dict) and isinstance(config.get("synth"), str) and "stages" not in config \
                and "inputs" in config:
            used |= {overlay, ROOT / config["synth"]}
    unused = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "configs").rglob("*.yaml") if p not in used)
    # parsed below: the RGB-only ablation
    assert unused == ["configs/gaze/intention_rgb_branch.yaml"]


def test_the_synthetic_paper_overlay_points_every_input_at_the_synthetic_world():
    overlay = yaml.safe_load((ROOT / "configs/paper/synthetic.yaml").read_text())
    paper = yaml.safe_load((ROOT / "configs/paper/pipeline.yaml").read_text())
    assert set(overlay["inputs"]) == set(paper["inputs"]) and "synth" not in [s["name"] for s in paper["stages"]]
    synthetic = Path(overlay["data"], "synthetic")
    assert all(synthetic in (Path(v), *Path(v).parents) for v in overlay["inputs"].values())
    assert Path(yaml.safe_load((ROOT / overlay["synth"]).read_text())["out"]) == synthetic


@pytest.mark.parametrize(("size", "extra"), [("demo", {}), ("paper", {}), ("study", {SIZE: 240})])
def test_the_drive_configs_parse_and_use_their_pipelines_roots(size, extra, capsys):
    roots = _roots(f"configs/{size}/pipeline.yaml")
    printed = _printed(["drive", "--config", str(ROOT / f"configs/{size}/drive.yaml")], capsys)
    logs = Path(roots["logs"])
    assert (Path(printed["out"]), Path(printed["corl2017"])) == (logs / "drive", _corl2017(roots))
    assert Path(printed["gaze"]) == logs / "gaze" / "intention" and _agent_runs(logs, extra) in printed["agents"]


def test_the_study_trains_every_agent_at_three_nested_sizes_spanning_16x():
    """The study's agents: 6 agents x 3 sizes (15, 60, 240 files: 3,000 to 48,000 frames) x 5 seeds, each in its
    size's folder; the drive at the largest size; the report reads the same sizes, agents and seeds."""
    roots = _roots("configs/study/pipeline.yaml")
    expander = Pipeline(Path(roots["logs"]), roots, cli=lambda argv: 0)
    stages = {s.name: s for s in pipeline_stages("configs/study/pipeline.yaml")}
    fits = [stages["agents"], stages["agents_masks"]]  # the paper's question first, then soft and baseline
    runs = [expander.fill(stage.run_name, extra) for stage in fits for extra in expander.expand(stage)]
    report = yaml.safe_load((ROOT / "configs/study/report.yaml").read_text())
    sizes = sorted(stages["agents"].foreach[SIZE])
    assert all(sorted(stage.foreach[SIZE]) == sizes for stage in fits)
    assert sizes == report["sizes"] == [15, 60, 240] and sizes[-1] // sizes[0] == 16
    assert stages["drive"].foreach == {SIZE: [sizes[-1]]} and set(stages["drive"].after) == {"agents", "agents_masks"}
    assert len(runs) == len(set(runs)) == 90 and "agents/files240/dual_raw/seed5" in runs
    assert runs[:5] == [f"agents/files15/raw/seed{s}" for s in range(1, 6)] and runs[20] == "agents/files240/raw/seed1"
    assert {a for stage in fits for a in stage.foreach["agent"]} == set(report["agents"]) and len(report["seeds"]) == 5
    assert all(report["agent_run"].format(train_files=n, agent=a, seed=s) in runs
               for n in sizes for a in report["agents"] for s in report["seeds"])
    synth = yaml.safe_load((ROOT / "configs/study/synth.yaml").read_text())["cil"]
    held_out = yaml.safe_load((ROOT / "configs/study/agents.yaml").read_text())["data"]["init_args"]["val_files"]
    # the largest size is every file but the validation set held out after them, in the same town
    assert synth["train"] == [{"town": "Town01", "files": 240}, {"town": "Town01", "files": held_out}]
    assert synth["frames_per_file"] * 15 == 3000 and held_out == 6


def test_the_study_seeds_train_every_agent_of_the_largest_size_with_20_seeds_and_drive_them():
    """configs/study/seeds.yaml: the study's six agents at its largest size, seeds 1-20 (1-5 named as the study's
    own runs, so they are skipped when the study has run; dual and raw first), on the study's roots, as the study
    trains them; its drive globs that size's runs into a folder of its own; its report reads the same agents, 20
    seeds, that size and that folder."""
    study, seeds = _roots("configs/study/pipeline.yaml"), _roots("configs/study/seeds.yaml")
    assert {k: seeds[k] for k in ("logs", "data")} == {k: study[k] for k in ("logs", "data")}
    expander = Pipeline(Path(seeds["logs"]), seeds, cli=lambda argv: 0)
    stages = {s.name: s for s in pipeline_stages("configs/study/seeds.yaml")}
    report = {**yaml.safe_load((ROOT / "configs/study/report.yaml").read_text()),
              **yaml.safe_load((ROOT / "configs/study/report_seeds.yaml").read_text())}
    largest = max(yaml.safe_load((ROOT / "configs/study/report.yaml").read_text())["sizes"])
    runs = [expander.fill(stages["agents_seeds"].run_name, e) for e in expander.expand(stages["agents_seeds"])]
    assert sorted(runs) == sorted(f"agents/files{largest}/{a}/seed{s}" for a in report["agents"] for s in range(1, 21))
    assert runs[0] == f"agents/files{largest}/dual/seed1" and runs[20] == f"agents/files{largest}/raw/seed1"
    study_stages = {s.name: s for s in pipeline_stages("configs/study/pipeline.yaml")}
    assert stages["agents_seeds"].configs() == study_stages["agents"].configs()
    assert stages["agents_seeds"].args == study_stages["agents"].args
    assert stages["drive_seeds"].foreach == {SIZE: [largest]}
    drive = shlex.split(expander.fill(stages["drive_seeds"].run, {SIZE: largest}))
    assert yaml.safe_load(drive[drive.index("--agents") + 1]) == ["expert", "blind", f"{seeds['logs']}/agents/files{largest}/*/seed*"]
    assert (report["seeds"], report["sizes"], report["drive_run"]) == (list(range(1, 21)), [largest], "drive_seeds")
    assert drive[drive.index("--out") + 1] == f"{seeds['logs']}/drive_seeds"


def test_the_rgb_only_intention_ablation_parses(capsys):
    files = ["trainer/gaze.yaml", "data/gaze.yaml", "gaze/intention_rgb_branch.yaml", "paper/gaze.yaml"]
    printed = _printed(["fit", *(x for f in files for x in ("--config", str(ROOT / "configs" / f)))], capsys)
    assert printed["model"]["init_args"]["model"]["init_args"]["domains"] == ["rgb"]
    assert printed["trainer"]["logger"]["init_args"]["version"] == "gaze/intention_rgb_branch"


@pytest.mark.parametrize(("flag", "given", "parsed"), [("limit_val_batches", "1", 1), ("limit_val_batches", "1.0", 1.0),
                                                       ("limit_test_batches", "0.25", 0.25), ("overfit_batches", "3", 3)])
def test_batch_counts_stay_counts(flag, given, parsed, capsys, tmp_path):
    """`--trainer.limit_val_batches 1` is one batch (an int), not all of them (1.0); the same from a YAML file."""
    files = ["trainer/agent.yaml", "data/driving.yaml", "agents/raw.yaml", "demo/agents.yaml"]
    configs = [x for f in files for x in ("--config", str(ROOT / "configs" / f))]
    value = _printed(["fit", *configs, f"--trainer.{flag}", given], capsys)["trainer"][flag]
    assert value == parsed and type(value) is type(parsed)
    overlay = tmp_path / "limits.yaml"
    overlay.write_text(f"trainer:\n  {flag}: {given}\n")
    value = _printed(["fit", *configs, "--config", str(overlay)], capsys)["trainer"][flag]
    assert value == parsed and type(value) is type(parsed)


@pytest.mark.parametrize("name", DATASETS)
def test_the_real_data_sets_train_dreyeve_and_the_intention_model(name, capsys):
    """configs/datasets/<name>: the data set's reader into a 448/112 cache (the paper's sizes: its fit stages are
    checked above), then the branches, DR(eye)VE fused, the intention-branched model and Table I of the two."""
    prepare = _printed(["prepare", "--config", str(ROOT / f"configs/datasets/{name}/prepare.yaml")], capsys)
    assert (prepare["reader"], prepare["full_size"], prepare["coarse_size"], prepare["window"]) == (name, 448, 112, 12)
    stages = {s.name: s for s in pipeline_stages(f"configs/datasets/{name}/pipeline.yaml")}
    assert list(stages) == ["prepare", "gaze_branches", "gaze_fusion", "gaze_intention", "gaze_baselines", "table1"]
    models = [yaml.safe_load((ROOT / stages[s].configs()[2]).read_text())["model"]["init_args"]["model"]["class_path"]
              for s in ("gaze_fusion", "gaze_intention")]
    assert models == ["MultiBranch", "IntentionBranched"]


def test_the_dreyeve_config_splits_as_scout():
    """DR(eye)VE's prepare config: SCOUT's 1-34 train, 35-37 val, 38-74 test (the authors' 01-37 / 38-74 have no val)."""
    patterns = yaml.safe_load((ROOT / "configs/datasets/dreyeve/prepare.yaml").read_text())["splits"]
    names = [f"dreyeve_{n:02d}" for n in range(1, 75)]
    splits = assign_splits(names, patterns, {})
    assert [n for n in names if splits[n] == "val"] == ["dreyeve_35", "dreyeve_36", "dreyeve_37"]
    assert [n for n in names if splits[n] == "test"] == names[37:] and splits["dreyeve_34"] == "train"
