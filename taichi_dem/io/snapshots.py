"""Snapshots of the grain state: NPZ for Python users, VTK (.vtu) for ParaView."""
from __future__ import annotations

import numpy as np

from .atomic import atomic_path

FIELDS = ("position", "velocity", "angular_velocity", "angle", "radius")


def save_npz(path: str, snap: dict, **extra):
    """All state arrays of ``snap`` (and scalars in ``extra``, e.g. time=...) in one .npz."""
    arrays = {k: np.asarray(v) for k, v in snap.items()}
    arrays.update({k: np.asarray(v) for k, v in extra.items()})
    with atomic_path(path, ".npz") as tmp:
        np.savez_compressed(tmp, **arrays)


def save_vtk(path: str, snap: dict):
    """Grains as VTK unstructured points (``path`` ends in .vtu): radius, velocity,
    angular_velocity and speed as point data, for ParaView's Glyph filter."""
    from pyevtk.hl import pointsToVTK

    if not path.endswith(".vtu"):
        raise ValueError(f"path must end in .vtu, got {path!r}")
    pos = np.ascontiguousarray(snap["position"], dtype=np.float64)
    vel = np.asarray(snap["velocity"], np.float64)
    spin = np.asarray(snap["angular_velocity"], np.float64)
    data = {
        "radius": np.ascontiguousarray(snap["radius"], dtype=np.float64),
        "speed": np.ascontiguousarray(np.linalg.norm(vel, axis=1)),
        "velocity": tuple(np.ascontiguousarray(vel[:, k]) for k in range(3)),
        "angular_velocity": tuple(np.ascontiguousarray(spin[:, k]) for k in range(3)),
    }
    with atomic_path(path, ".vtu") as tmp:
        pointsToVTK(tmp[: -len(".vtu")], pos[:, 0].copy(), pos[:, 1].copy(), pos[:, 2].copy(), data=data)
    return path


def load_npz(path: str) -> dict:
    with np.load(path) as f:
        return {k: f[k] for k in f.files}
