"""Particle snapshots for ParaView (VTK unstructured points via pyevtk)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_particles(path_without_suffix: str | Path, positions, velocities, radii, fixed) -> Path:
    """Write ``path.vtu`` with point data radius (m), velocity (m/s, 3 components) and fixed (0/1)."""
    from pyevtk.hl import pointsToVTK

    path = Path(path_without_suffix)
    path.parent.mkdir(parents=True, exist_ok=True)
    pos = np.ascontiguousarray(positions, dtype=float)
    vel = np.ascontiguousarray(velocities, dtype=float)
    data = {
        "radius": np.ascontiguousarray(radii, dtype=float),
        "velocity": (np.ascontiguousarray(vel[:, 0]), np.ascontiguousarray(vel[:, 1]),
                     np.ascontiguousarray(vel[:, 2])),
        "fixed": np.ascontiguousarray(fixed, dtype=float),
    }
    out = pointsToVTK(str(path), np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1]),
                      np.ascontiguousarray(pos[:, 2]), data=data)
    return Path(out)
