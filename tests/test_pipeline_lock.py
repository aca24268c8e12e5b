"""One pipeline per folder (gazeattn.pipeline_lock): a `gazeattn demo` on a root that another process holds is
refused before it writes anything, the lock dies with its holder (SIGKILL included), roots that are one folder
or nested do not block themselves, and no child of the holder holds or releases the lock."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from config_helpers import ROOT

from gazeattn.cli import main
from gazeattn.errors import GazeattnError
from gazeattn.io import TEMPORARY
from gazeattn.pipeline_lock import LOCK_NAME, hold_roots
from gazeattn.runs import write_table1_row

HOLDER = """
import sys, time
from gazeattn.pipeline_lock import hold_roots
with hold_roots(sys.argv[1:]):
    print("held", flush=True)
    time.sleep(60)
"""

# a child of the holder, forked plainly or from a multiprocessing fork server, has no descriptor on the lock
# file, leaves the lock held when it leaves the holder's block and when it ends
CHILDREN = """
import fcntl, multiprocessing, os, sys
from gazeattn.pipeline_lock import hold_roots

def held(lock):
    fd = os.open(lock, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)

def unheld_here(lock):
    links = []
    for fd in os.listdir("/proc/self/fd"):
        try:
            links.append(os.readlink(f"/proc/self/fd/{fd}"))
        except FileNotFoundError:  # listdir's own descriptor, closed by now
            pass
    return lock not in links

def child(lock):
    sys.exit(0 if unheld_here(lock) and held(lock) else 1)

if __name__ == "__main__":
    with hold_roots([sys.argv[1]]) as (lock,):
        lock = str(lock)
        pid = os.fork()
        if pid == 0:
            ok = unheld_here(lock) and held(lock)
        else:
            fork = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
            still = held(lock)  # after the forked child left the block and ended
            proc = multiprocessing.get_context("forkserver").Process(target=child, args=(lock,))
            proc.start()
            proc.join()
            print(fork, proc.exitcode, still and held(lock))
    if pid == 0:  # the forked child, out of the block while its parent is still in it
        os._exit(0 if ok and held(lock) else 1)
"""


def _tree(root: Path) -> list[str]:
    """Every file and folder under `root`, relative to it."""
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _config(tmp_path: Path, logs: str = "logs", report: str = "report", data: str = "data", run: str = "m") -> Path:
    """A one-stage pipeline (Table I of one model's row) over roots in tmp_path; `run` names its input row."""
    write_table1_row(tmp_path / "rows" / "m", {"model": "m", "kld": 1.0, "cc": 0.5, "kld_driving": 1.1,
                                               "cc_driving": 0.4})
    config = tmp_path / f"pipeline_{logs.replace('/', '_')}.yaml"
    config.write_text(f"logs: {tmp_path / logs}\nreport: {tmp_path / report}\ndata: {tmp_path / data}\n"
                      f"stages:\n  - name: table1\n    run: table1 --runs '[{tmp_path / 'rows' / run}]' "
                      "--out {report}/table1.md\n")
    return config


@pytest.fixture()
def holder():
    """Start a process holding the given roots (it sleeps there); killed at the end if still alive."""
    procs = []

    def start(*roots: Path) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-c", HOLDER, *map(str, roots)], stdout=subprocess.PIPE, text=True,
                                env={**os.environ, "PYTHONPATH": str(ROOT)})
        procs.append(proc)
        assert proc.stdout.readline() == "held\n"
        return proc

    yield start
    for proc in procs:
        proc.kill()
        proc.wait()


def test_a_demo_on_a_held_root_is_refused_without_writing_and_runs_once_the_holder_is_killed(tmp_path, holder,
                                                                                           capsys):
    config = _config(tmp_path)
    other = holder(tmp_path / "report")  # the last in sorted order: refused before the others are created
    before = _tree(tmp_path)
    assert main(["demo", "--config", str(config), "--jobs", "1"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"gazeattn: error: {tmp_path / 'report'}: in use by a running gazeattn demo (pid {other.pid}); "
        "one pipeline per folder at a time"]
    assert _tree(tmp_path) == before  # no logs/ or data/ (so no pipeline/ folder), not even a lock file

    other.kill()  # SIGKILL: the lock file stays, its lock goes with the process
    other.wait()
    assert main(["demo", "--config", str(config), "--jobs", "1"]) == 0, capsys.readouterr().err
    assert (tmp_path / "report" / "table1.md").is_file() and (tmp_path / "logs" / "pipeline" / "times.md").is_file()
    with hold_roots([tmp_path / "logs", tmp_path / "report", tmp_path / "data"]):
        pass  # released at the end of the demo


def test_one_folder_given_twice_and_nested_roots_do_not_block_themselves(tmp_path, capsys):
    logs = tmp_path / "logs"
    with hold_roots([logs, tmp_path / "logs" / ".." / "logs", logs / "report"]) as locks:
        assert locks == [logs / LOCK_NAME, logs / "report" / LOCK_NAME]  # each folder once, in order
    config = _config(tmp_path, logs="logs", report="logs/report", data="logs")
    assert main(["demo", "--config", str(config), "--jobs", "1"]) == 0, capsys.readouterr().err
    assert (logs / "report" / "table1.md").is_file()
    assert (logs / LOCK_NAME).is_file() and not TEMPORARY.match(LOCK_NAME)  # not swept as a temporary


def test_the_message_names_the_holders_pid_or_another_process(tmp_path):
    with hold_roots([tmp_path / "b"]) as (lock,):
        assert lock.read_text() == f"{os.getpid()}\n"
        with pytest.raises(GazeattnError) as refused, hold_roots([tmp_path / "a", tmp_path / "b"]):
            pass
        assert str(refused.value) == (f"{tmp_path / 'b'}: in use by a running gazeattn demo (pid {os.getpid()}); "
                                      "one pipeline per folder at a time")
        assert not (tmp_path / "a").exists()  # refused at the held folder, before creating the other
        lock.write_text("not a pid\n")  # a holder that has not written its pid yet
        with pytest.raises(GazeattnError, match=r"in use by a running gazeattn demo \(another process\)"), \
                hold_roots([tmp_path / "b"]):
            pass
    assert lock.read_text() == ""  # the pid goes with the lock


def test_the_roots_are_released_however_the_block_or_the_demo_ends(tmp_path, capsys):
    with pytest.raises(RuntimeError), hold_roots([tmp_path]):
        raise RuntimeError("a stage failed")
    with hold_roots([tmp_path]):
        pass
    config = _config(tmp_path, run="missing")
    assert main(["demo", "--config", str(config), "--jobs", "1"]) == 2  # the stage fails
    assert "stage command failed" in capsys.readouterr().err
    with hold_roots([tmp_path / "logs", tmp_path / "report", tmp_path / "data"]):
        pass


def test_no_child_of_the_holder_holds_or_releases_the_lock(tmp_path):
    script = tmp_path / "children.py"
    script.write_text(CHILDREN)
    out = subprocess.run([sys.executable, str(script), str(tmp_path / "root")], text=True,
                         capture_output=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert out.stdout.split() == ["0", "0", "True"], out.stderr  # fork, fork-server child, still held
