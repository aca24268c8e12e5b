"""No pickled code runs: checkpoints load with weights_only=True, no pickle caches, config paths are only paths."""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import pytest
import torch
from reliability_helpers import agent_args, cil_root

from gazeattn.checkpoints import load_model_weights
from gazeattn.cli import main
from gazeattn.errors import DataError
from gazeattn.models.dreyeve import SaliencyBranch

PACKAGE = Path(__file__).resolve().parents[1] / "gazeattn"


class Payload:
    """Unpickling this creates `marker`: the proof that a loader executed pickled code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _evil_checkpoint(tmp_path: Path) -> tuple[Path, Path]:
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "global_step": 1, "payload": Payload(marker)}, path)
    with open(path, "rb") as f:  # the payload is really there: a plain unpickler would run it
        assert b"touch" in f.read()
    return path, marker


def test_a_checkpoint_carrying_code_is_refused_by_the_model_loader(tmp_path):
    path, marker = _evil_checkpoint(tmp_path)
    model = SaliencyBranch("rgb", frames=4, coarse_size=16, full_size=32, crop_size=16, width=0.0625)
    with pytest.raises(DataError, match=r"evil\.ckpt: not a readable torch checkpoint \(UnpicklingError\)"):
        load_model_weights(model, path)  # fusion (MultiBranch) and predict (AttentionPredictor) load through it
    assert not marker.exists()


def test_a_checkpoint_carrying_code_is_refused_by_fit_ckpt_path(tmp_path):
    path, marker = _evil_checkpoint(tmp_path)
    args = agent_args(cil_root(tmp_path), tmp_path / "logs", steps=2)
    with pytest.raises(pickle.UnpicklingError, match="Weights only load failed"):
        main(["fit", *args, "--ckpt_path", str(path)])
    assert not marker.exists()


LOADS = re.compile(r"(?<![\w.])(torch\.load|np\.load|numpy\.load|pickle\.loads?|yaml\.load|yaml\.unsafe_load|eval|exec|"
                   r"os\.system|os\.popen|subprocess\.\w+)\s*\(")  # fmt: skip


def test_every_loader_in_the_package_is_pickle_free():
    calls = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        for match in LOADS.finditer(text):
            line = text[text.rfind("\n", 0, match.start()) + 1 : text.find("\n", match.end())]
            calls.append((path.relative_to(PACKAGE).as_posix(), match.group(1), line.strip()))
        assert "allow_pickle=True" not in text and "weights_only=False" not in text, path
        assert "import pickle" not in text and "import dill" not in text, path
    assert calls, "the pattern finds nothing: it is broken"
    for name, func, line in calls:
        if func.startswith("subprocess."):  # the pipeline's jobs: this Python on an argument list, never a shell
            assert name == "pipeline.py" and "[sys.executable, " in line and "shell" not in line, (name, line)
            continue
        if func in ("np.load", "numpy.load"):  # npz archives of plain arrays (per-frame test errors)
            assert "allow_pickle=False" in line, (name, line)
            continue
        assert func == "torch.load" and "weights_only=True" in line, (name, line)


@pytest.mark.parametrize("payload", ["$(touch {m})", "`touch {m}`", "x; touch {m}", "x && touch {m} #"])
def test_paths_in_configs_are_never_executed(tmp_path, capsys, monkeypatch, payload):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "pwned"
    root = payload.format(m=marker)
    assert main(["prepare", "--root", root, "--cache", str(tmp_path / "cache")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gazeattn: error: ") and root in err and len(err.strip().splitlines()) == 1
    args = agent_args(Path(root), tmp_path / "logs", steps=1)
    assert main(["fit", *args]) == 2
    assert f"{root}/SeqTrain: CIL split folder not found" in capsys.readouterr().err
    assert not marker.exists() and not (tmp_path / "cache").exists()
