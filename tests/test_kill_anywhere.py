"""Killed anywhere, finished the same: `gazeattn demo` of a miniature of the whole demo pipeline
(tests/conf/kill_pipeline.yaml: commands with worker pools, fits, tests, attention maps, the closed loop, the
report) is killed with SIGKILL at random moments, covering every stage kind, and rerun after each kill. The
final tables, sidecars, episodes and report equal those of an uninterrupted run, no temporary file is left, and
after each kill no process of the killed run is left.

The moments are drawn from a seed that the test prints (GAZEATTN_KILL_SEED=<seed> reruns the same draw): each
kill waits for the first run of its kind that the rerun does not skip (a command or fit starting, a test starting,
the report starting), then a random share of how long that kind took in the uninterrupted run.
"""

from __future__ import annotations

import os
import queue
import random
import re
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import h5py
import numpy as np
import pytest
from config_helpers import ROOT

from gazeattn.io import TEMPORARY

SEED = int(os.environ.get("GAZEATTN_KILL_SEED", "2026"))
PIPELINE = ["-m", "gazeattn", "demo", "--config", "conf/kill_pipeline.yaml", "--jobs", "2"]
TAG = "GAZEATTN_KILL_TEST_TAG"
LINE = re.compile(r"^\[demo\] (?P<label>[^:]+): (?P<what>running|testing its checkpoint|done in|complete, skipped)")
COMMANDS = ("synth", "prepare", "attention", "drive")
# the kinds killed, in pipeline order; a kind no kill of its own hit (its run ended first) is tried again, up to
# RETRIES more times. A command is killed once: killed part way, prepare and the attention maps resume alone in
# tests/test_resume.py and the drive in tests/test_drive_command.py, and a second command kill cost
# this test a fifth of its time (make test had to stay within 5 minutes on a 2-core AMD EPYC, 2026-12-23)
PLAN = ("command", "fit", "test", "report")
RETRIES = 2


def kind_of(label: str, what: str) -> str | None:
    """The stage kind a console line starts: command, fit, test or report (None: not a start)."""
    stage = label.split(" ")[0]
    if what == "testing its checkpoint":
        return "test"
    if what != "running":
        return None
    return "report" if stage == "report" else "command" if stage in COMMANDS else "fit"


def workspace(path: Path) -> Path:
    path.mkdir()
    (path / "configs").symlink_to(ROOT / "configs", target_is_directory=True)
    (path / "conf").symlink_to(ROOT / "tests" / "conf", target_is_directory=True)
    return path


class Attempt:
    """One `gazeattn demo` process, its console lines read as they come (time, label, what)."""

    def __init__(self, cwd: Path):
        self.tag = uuid.uuid4().hex
        env = {**os.environ, TAG: self.tag, "PYTHONPATH": str(ROOT)}
        self.proc = subprocess.Popen([sys.executable, *PIPELINE], cwd=cwd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: queue.Queue = queue.Queue()
        self.text: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.text.append(line)
            match = LINE.match(line)
            if match:
                self.lines.put((time.perf_counter(), match["label"], match["what"]))
        self.lines.put(None)

    def events(self):
        while (item := self.lines.get()) is not None:
            yield item

    def finish(self) -> None:
        assert self.proc.wait(timeout=900) == 0, "".join(self.text[-30:])


def spans(attempt: Attempt) -> dict[str, float]:
    """Per kind, the shortest time from a start line to its run's next line (how long that kind lasts)."""
    started, shortest = {}, {}
    for t, label, what in attempt.events():
        kind = kind_of(label, what)
        if label in started:
            k, t0 = started.pop(label)
            shortest[k] = min(shortest.get(k, np.inf), t - t0)
        if kind is not None:
            started[label] = (kind, t)
    attempt.finish()
    return shortest


def processes_of(tag: str) -> list[str]:
    """The command lines of live processes whose environment carries the tag."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            environ = Path("/proc", pid, "environ").read_bytes()
            if f"{TAG}={tag}".encode() in environ.split(b"\0"):
                found.append(f"{pid}: " + Path("/proc", pid, "cmdline").read_bytes().replace(b"\0", b" ").decode())
        except OSError:
            continue
    return found


def kill_at(attempt: Attempt, kind: str, share: float, span: float) -> str | None:
    """Kill the attempt `share` x `span` seconds after its first start line of `kind`; what was running then
    (the kinds of the runs started and not finished), or None if it finished first."""
    running: dict[str, str] = {}
    deadline, trigger = None, None
    while True:
        try:
            item = attempt.lines.get(timeout=0.02 if deadline else 600)
        except queue.Empty:
            item = ()
        if item is None:
            attempt.finish()
            return None
        if item:
            _, label, what = item
            k = kind_of(label, what)
            if k is not None:
                running[label] = k
            else:
                running.pop(label, None)
            if deadline is None and k == kind:
                deadline, trigger = time.perf_counter() + share * span, label
            elif label == trigger and what == "complete, skipped":  # done in an earlier attempt: the next one
                deadline = trigger = None
        if deadline is not None and time.perf_counter() >= deadline:
            os.kill(attempt.proc.pid, signal.SIGKILL)
            attempt.proc.wait()
            return " + ".join(sorted(set(running.values()))) or "between runs"


def outputs(root: Path) -> dict[str, object]:
    """What the pipeline's results are: report files, tables, episodes, and the sidecars' arrays."""
    out: dict[str, object] = {}
    for path in sorted((root / "reports" / "kill").glob("*")):
        if path.suffix in (".md", ".csv"):
            out[path.name] = path.read_text()
    out["episodes"] = (root / "lightning_logs" / "kill" / "drive" / "episodes.jsonl").read_text()
    for path in sorted((root / "data" / "kill" / "corl2017" / "attention").rglob("*.h5")):
        with h5py.File(path, "r") as f:
            out[str(path.relative_to(root))] = {k: f[k][()] for k in f}
    for run in ("gaze/rgb_branch", "gaze/intention", "agents/hard/seed1"):
        for row in (root / "lightning_logs" / "kill" / run).glob("table*_row.csv"):
            out[f"{run}/{row.name}"] = row.read_text()
    return out


def leftovers(root: Path) -> list[str]:
    """The atomic writers' temporaries anywhere under the workspace (gazeattn.io.TEMPORARY)."""
    return [str(Path(folder, name).relative_to(root)) for folder, dirs, files in os.walk(root)
            for name in [*dirs, *files] if TEMPORARY.match(name)]


def test_a_pipeline_killed_anywhere_finishes_as_an_uninterrupted_one(tmp_path):
    print(f"kill seed {SEED} (rerun this draw: GAZEATTN_KILL_SEED={SEED})")
    whole = workspace(tmp_path / "whole")
    shortest = spans(Attempt(whole))
    assert set(shortest) == {"command", "fit", "test", "report"}, shortest

    rng = random.Random(SEED)
    cut = workspace(tmp_path / "cut")
    hit, log = set(), []
    for kind in PLAN:
        for _ in range(1 + RETRIES):
            share = rng.random()
            attempt = Attempt(cut)
            # within half the shortest span: the uninterrupted run goes first in make test, beside the other worker's
            # heaviest test, and later attempts ran up to twice as fast (a report then finished before its kill)
            state = kill_at(attempt, kind, share, 0.5 * shortest[kind])
            log.append(f"{kind} +{share:.2f}: {state}")
            if state is None:
                break  # the pipeline finished first: nothing is left to kill
            hit |= set(state.split(" + "))
            for _ in range(300):  # loader workers notice a dead parent within a few seconds
                left = processes_of(attempt.tag)
                if not left:
                    break
                time.sleep(0.1)
            assert not left, f"processes of the killed run left ({log[-1]}):\n" + "\n".join(left)
            if kind in hit:
                break
    print("\n".join(log))
    final = Attempt(cut)
    final.finish()
    assert {"command", "fit", "test", "report"} <= hit, log

    a, b = outputs(whole), outputs(cut)
    assert a.keys() == b.keys() and len(a) > 10, sorted(set(a) ^ set(b))
    for key, value in a.items():
        if isinstance(value, dict):
            assert value.keys() == b[key].keys(), key
            for name, array in value.items():
                np.testing.assert_array_equal(b[key][name], array, err_msg=f"{key}:{name} ({log})")
        else:
            assert b[key] == value, f"{key} differs after the kills {log}"
    assert leftovers(cut) == [], log
    assert "report.md" in a and "Table III" in a["report.md"]


@pytest.mark.parametrize(("label", "what", "kind"), [
    ("synth", "running", "command"), ("drive", "running", "command"), ("report", "running", "report"),
    ("agents agent=raw", "running", "fit"), ("agents agent=raw", "testing its checkpoint", "test"),
    ("gaze_intention", "done in", None), ("synth", "complete, skipped", None)])
def test_console_lines_name_their_kind(label, what, kind):
    assert kind_of(label, what) == kind
