"""A JSON file of a data set or cache, read or refused in one line naming the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from gazeattn.errors import DataError

__all__ = ["read_json"]


def read_json(path: Path, missing: str = "missing file") -> Any:
    """The parsed contents of `path`; DataError(path, `missing`) when it does not exist, DataError(path,
    "unreadable JSON (...)") when it cannot be read or parsed."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise DataError(path, missing) from None
    except (OSError, ValueError) as err:
        raise DataError(path, f"unreadable JSON ({err})") from None
