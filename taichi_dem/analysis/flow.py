"""Flow numbers of a rotating drum: dynamic angle of repose, Froude number.

Cross-section frame: ``axis`` (the drum axis), ``up`` (against gravity, made
normal to the axis) and ``horizontal = axis x up``. For a positive angular
velocity about ``axis`` the drum bottom moves towards ``-horizontal``, so
the bed rises on the ``-horizontal`` side.
"""
from __future__ import annotations

import math

import numpy as np

from ..fill import _frame
from ..walls import Drum


def froude_number(drum: Drum, angular_velocity: float, g: float = 9.81) -> float:
    """Fr = Omega^2 R_d / g: centripetal over gravitational acceleration at the shell."""
    return angular_velocity**2 * drum.radius / g


def angle_of_repose(position, radius, drum: Drum, angular_velocity: float,
                    gravity=(0.0, 0.0, -9.81), n_bins: int = 16, central: float = 0.6) -> float:
    """Dynamic angle of repose [degrees] of the bed's free surface.

    How it is measured: grains are projected onto the drum's cross-section
    (coordinates ``h`` horizontal, ``v`` up, about the drum centre). The
    horizontal extent of the bed, ``[h_min, h_max]``, is cut into ``n_bins``
    bins and the central ``central`` fraction of them is kept (the surface
    bends near the shell). In each bin the surface height is the top of the
    highest grain (``v + R``). A least-squares line ``v = a h + b`` through
    these points gives the angle ``atan(-s a)``, ``s`` the sign of the
    rotation, so it is positive when the surface rises towards the side the
    drum carries grains up (and for ``s = 0`` the angle of the surface rising
    towards ``-horizontal``). Returns NaN with fewer than 3 usable bins.
    """
    position = np.asarray(position, float)
    radius = np.broadcast_to(np.asarray(radius, float), (len(position),))
    _, up, horizontal = _frame(drum.axis, gravity)
    rel = position - np.asarray(drum.center, float)
    h = rel @ horizontal
    v = rel @ up + radius
    h_min, h_max = h.min(), h.max()
    edges = np.linspace(h_min, h_max, n_bins + 1)
    keep = int(round(n_bins * (1 - central) / 2))
    hs, vs = [], []
    for b in range(keep, n_bins - keep):
        sel = (h >= edges[b]) & (h < edges[b + 1])
        if np.any(sel):
            k = np.argmax(np.where(sel, v, -np.inf))
            hs.append(0.5 * (edges[b] + edges[b + 1]))
            vs.append(v[k])
    if len(hs) < 3:
        return float("nan")
    slope = np.polyfit(hs, vs, 1)[0]
    sign = 1.0 if angular_velocity >= 0 else -1.0
    return math.degrees(math.atan(-sign * slope))
