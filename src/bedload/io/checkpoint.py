"""Checkpoints: a flat dict of numpy arrays in one ``.npz`` file, written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bedload.errors import InputError
from bedload.io.atomic import atomic_path


def save_state(path: str | Path, state: dict[str, np.ndarray]) -> Path:
    """Write ``state`` to ``path`` (temp file + rename: a crash leaves the previous checkpoint intact)."""
    path = Path(path)
    with atomic_path(path, suffix=".npz.tmp") as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, **state)
    return path


def load_state(path: str | Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"checkpoint '{path}' does not exist: nothing to resume")
    with np.load(path, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}
