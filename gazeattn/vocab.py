"""Names shared by every stage: high-level commands, frame labels and control outputs, with their index order."""

from __future__ import annotations

COMMANDS = ("follow", "left", "right", "straight", "none")
COMMAND_INDEX = {name: i for i, name in enumerate(COMMANDS)}
NUM_INTENTIONS = 4  # gaze-model branches: follow, left, right, straight ('none' uses follow)
LABELS = ("driving", "traffic")
TASKS = ("steer", "throttle", "brake", "speed")  # the agents' outputs and targets, in column order

# CoRL2017 / CARLA 0.8 planner codes in targets column 24
CIL_CODE_TO_COMMAND = {2: 0, 3: 1, 4: 2, 5: 3}
COMMAND_TO_CIL_CODE = {v: k for k, v in CIL_CODE_TO_COMMAND.items()}
CIL_NO_COMMAND_CODE = 0.0


def command_from_cil(code: float) -> int:
    """Branch index 0..4 of a CoRL2017 command code (2, 3, 4, 5 -> 0..3; anything else -> 4, none)."""
    return CIL_CODE_TO_COMMAND.get(int(round(code)), 4) if code == code else 4


def intention(command: int) -> int:
    """Gaze-model branch 0..3 of a command index (none -> follow)."""
    return command if command < NUM_INTENTIONS else 0
