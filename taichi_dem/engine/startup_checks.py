"""Checks of the initial state, run once when a simulation is built.

Grains that start outside a drum or behind a plane are refused; grains that
start overlapping are warned about (not refused: coincident grains are a
supported hard case, pushed apart along a defined normal). A Taichi runtime
initialised with fast math (``ti.init``'s default, when a script calls it
itself) is warned about: the runs' bits are then not the promised ones.
"""
from __future__ import annotations

import warnings

import numpy as np
import taichi as ti

from ..core import host_copies


def warn_fast_math():
    """Warn when Taichi runs with fast math that ``TAICHI_DEM_FAST_MATH=1`` did not ask for:
    ``taichi_dem.init`` turns it off, a script's own ``ti.init`` leaves it on, and then a
    step's bits depend on the neighbour lists' contents and the CPU
    (see ``backend.fast_math_requested``)."""
    from ..core.backend import fast_math_requested
    if ti.lang.impl.current_cfg().fast_math and not fast_math_requested():
        warnings.warn("Taichi was initialised with fast_math=True (ti.init's default): results are not "
                      "bit for bit reproducible across a resume, another skin or another CPU; initialise "
                      "with taichi_dem.init() or ti.init(..., fast_math=False)", RuntimeWarning, stacklevel=4)


def check_inside_walls(walls, position, radius, tolerance=0.01):
    """Raise ``ValueError`` if a grain starts outside a wall (behind a plane, out of a drum,
    cutting into a mesh) by more than ``tolerance`` of its radius: each wall type says which
    of its grains are misplaced (``wall.misplaced``)."""
    for k, w in enumerate(walls):
        out, where = w.misplaced(position, radius, tolerance)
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
    count, partner = host_copies.read([pool.count, pool.partner])
    if not count.any():
        return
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
