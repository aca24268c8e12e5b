"""SaliencyTask checkpoints as other code loads them: where the model's weights are and which class they fit.

A task checkpoint holds the LightningModule's `state_dict`, whose gaze-model weights carry the `model.` prefix
(the task's attribute), and `model_class`: the dotted class path of the model (SaliencyTask writes it), so a
checkpoint of another model is refused by name rather than by a mismatch deep in its weights. A plain state
dict of the model itself loads too. A checkpoint argument may name a run folder: its `checkpoint_of`.
Trainers of the `gazeattn` command write checkpoints through `AtomicCheckpointIO`: to a temporary name beside
the file, then renamed, so that a killed run leaves a whole checkpoint or none, and its temporary where the
pipeline's sweep finds it (Lightning's own writes go through a temporary file in the system's temp folder).
"""

from __future__ import annotations

from pathlib import Path

import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO
from torch import nn

from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.runs import resolve_checkpoint

MODEL_PREFIX = "model."  # the task's attribute holding the model
MODEL_CLASS = "model_class"  # checkpoint key: the model's dotted class path


class AtomicCheckpointIO(TorchCheckpointIO):
    """Lightning's torch checkpoint IO, writing a local checkpoint beside its target and renaming it
    (gazeattn.io.atomic_path); other file systems (URLs) as Lightning writes them."""

    def save_checkpoint(self, checkpoint, path, storage_options=None) -> None:
        if storage_options is not None or "://" in str(path):
            return super().save_checkpoint(checkpoint, path, storage_options)
        with atomic_path(path) as tmp:
            torch.save(checkpoint, tmp)
        return None


def model_class_name(model: nn.Module) -> str:
    """Dotted class path of a model, as SaliencyTask stores it in its checkpoints (`model_class`)."""
    return f"{type(model).__module__}.{type(model).__qualname__}"


def record_model_class(checkpoint: dict, model: nn.Module) -> None:
    """Store the model's class path in a checkpoint being saved (`on_save_checkpoint`)."""
    checkpoint[MODEL_CLASS] = model_class_name(model)


def load_model_weights(model: nn.Module, path: str | Path) -> Path:
    """Load `model`'s weights from a task checkpoint, a plain state dict or a run folder (its checkpoint);
    DataError naming the file if they do not fit. Returns the checkpoint file read."""
    path = resolve_checkpoint(path)
    if not path.is_file():
        raise DataError(path, "checkpoint not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 (any unpickling failure means the same to the user)
        raise DataError(path, f"not a readable torch checkpoint ({type(err).__name__})") from None
    if not isinstance(ckpt, dict):
        raise DataError(path, f"expected a checkpoint dict, got {type(ckpt).__name__}")
    expected = model_class_name(model)
    if "state_dict" in ckpt:
        found = ckpt.get(MODEL_CLASS)
        if found is not None and found != expected:
            raise DataError(path, f"model_class is {found}, expected {expected}")
        state = {k[len(MODEL_PREFIX):]: v for k, v in ckpt["state_dict"].items() if k.startswith(MODEL_PREFIX)}
    else:
        state = ckpt
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    wrong = [k for k in own if k in state and tuple(state[k].shape) != tuple(own[k].shape)]
    if missing or unexpected or wrong:
        first = (
            f"missing {missing[0]}"
            if missing
            else f"unexpected {unexpected[0]}"
            if unexpected
            else f"{wrong[0]} has shape {tuple(state[wrong[0]].shape)}, expected {tuple(own[wrong[0]].shape)}"
        )
        raise DataError(path, f"weights do not fit {expected} ({first})")
    model.load_state_dict(state)
    return path
