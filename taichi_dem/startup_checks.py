"""Checks of the initial state, run once when a simulation is built.

Grains that start outside a drum or behind a plane are refused; grains that
start overlapping are warned about (not refused: coincident grains are a
supported hard case, pushed apart along a defined normal).
"""
from __future__ import annotations

import warnings

import numpy as np

from .mesh_topology import distance_to_mesh
from .walls import Drum, MeshWall, PlaneWall


def check_inside_walls(walls, position, radius, tolerance=0.01):
    """Raise ``ValueError`` if a grain starts outside a wall (or, for a mesh, cutting into
    it) by more than ``tolerance`` of its radius."""
    for k, w in enumerate(walls):
        if isinstance(w, MeshWall):
            cell = 2.0 * float(radius.max())
            gap = distance_to_mesh(position - np.asarray(w.center), w.vertices - np.asarray(w.center),
                                   w.faces, cell)
            out = gap < (1.0 - tolerance) * radius
            where = "cutting into"
        elif isinstance(w, PlaneWall):
            rel = position - np.asarray(w.point)
            out = rel @ np.asarray(w.normal) < -tolerance * radius
            where = "behind"
        elif isinstance(w, Drum):
            rel = position - np.asarray(w.center)
            axial = rel @ np.asarray(w.axis)
            radial = np.linalg.norm(rel - axial[:, None] * np.asarray(w.axis), axis=1)
            out = radial + radius > w.radius + tolerance * radius
            if w.end_walls:
                out |= np.abs(axial) + radius > w.length / 2 + tolerance * radius
            where = "outside"
        else:
            raise TypeError(f"no start-up check for a {type(w).__name__}")
        if np.any(out):
            i = int(np.argmax(out))
            raise ValueError(f"grain {i} at {position[i].tolist()} (radius {radius[i]:.4g} m) starts {where} "
                             f"wall {k} ({type(w).__name__}); {int(out.sum())} grains do; "
                             "every grain must start inside the walls")


def warn_initial_overlaps(pool, snap, periodic, threshold=0.01, ids=None):
    """Warn when listed pairs overlap by more than ``threshold`` of the smaller radius.

    ``snap``: the state in the fields' coordinates and order; ``periodic``: the Periodic
    object; ``ids``: the grains' indices as added, per field index (names them in the warning).
    """
    count = pool.count.to_numpy()
    if not count.any():
        return
    partner = pool.partner.to_numpy()
    i, k = np.nonzero(np.arange(partner.shape[1])[None, :] < count[:, None])
    j = partner[i, k]
    d = snap["position"][i] - snap["position"][j]
    for a in range(3):
        if periodic.flags[a]:
            length = periodic.length_values[a]
            d[:, a] -= length * np.round(d[:, a] / length)
    r = snap["radius"]
    ratio = (r[i] + r[j] - np.linalg.norm(d, axis=1)) / np.minimum(r[i], r[j])
    worst = int(np.argmax(ratio))
    names = np.arange(len(r)) if ids is None else ids
    if ratio[worst] > threshold:
        warnings.warn(f"{int((ratio > threshold).sum())} pairs of grains start overlapping by more than "
                      f"{threshold:.0%} of the smaller radius (worst: grains {names[i[worst]]} and {names[j[worst]]}, "
                      f"{ratio[worst]:.1%}); they will be pushed apart violently", stacklevel=4)
