"""Flow numbers of a rotating drum: dynamic angle of repose, Froude number, their errors.

Cross-section frame: ``axis`` (the drum axis), ``up`` (against gravity, made
normal to the axis) and ``horizontal = axis x up``. For a positive angular
velocity about ``axis`` the drum bottom moves towards ``-horizontal``, so
the bed rises on the ``-horizontal`` side. Every angle here is in degrees,
positive when the surface rises towards the side the drum carries grains up
(for a drum at rest: rising towards ``-horizontal``).

Three measures of the bed's inclination:

* :class:`SurfaceAccumulator` (and :func:`surface_angle`): the free surface
  as the half-bulk iso-line of the time-averaged solid fraction of the
  cross-section, grains near the end walls left out, a line fitted over the
  central part of the surface. This is the one to cite.
* :meth:`SurfaceAccumulator.principal_angle` (and :func:`principal_angle`):
  the major axis of the second moment of the grains' cross-section positions.
* :meth:`SurfaceAccumulator.slice_angles` (and :func:`slice_angles`): the
  surface angle of each axial slice, which shows the end-wall effect.

:func:`block_average` gives the mean and its standard error for a time series
of per-snapshot values; :meth:`SurfaceAccumulator.block_average` does the same
for the time-averaged measures, from blocks of snapshots.

:func:`angle_of_repose` is the older single-snapshot estimate (the highest
grain per bin over the whole axial width); it is kept for the CSV rows of a
run, but lifted grains and the end walls bias it.
"""
from __future__ import annotations

import math

import numpy as np

from ..walls.plane_and_drum import drum_frame
from ..walls.plane_and_drum import Drum
from .statistics import BlockAverage, autocorrelation_time, block_average
from .surface import SurfaceAccumulator

__all__ = ["BlockAverage", "SurfaceAccumulator", "angle_of_repose", "autocorrelation_time", "block_average",
           "froude_number", "principal_angle", "slice_angles", "surface_angle"]


def froude_number(drum: Drum, angular_velocity: float, g: float = 9.81) -> float:
    """Fr = Omega^2 R_d / g: centripetal over gravitational acceleration at the shell."""
    return angular_velocity**2 * drum.radius / g


def angle_of_repose(position, radius, drum: Drum, angular_velocity: float,
                    gravity=(0.0, 0.0, -9.81), n_bins: int = 16, central: float = 0.6) -> float:
    """Dynamic angle of repose [degrees] of the bed's free surface, from one snapshot.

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

    Every grain counts, over the whole axial width: grains in flight, grains
    lifted along the shell and the steeper surface at the end walls all pull
    the angle up. :class:`SurfaceAccumulator` is the measure to cite.
    """
    position = np.asarray(position, float)
    radius = np.broadcast_to(np.asarray(radius, float), (len(position),))
    _, up, horizontal = drum_frame(drum.axis, gravity)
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


# --------------------------------------------------------------------------------------------
# plain functions


def _accumulate(position, radius, drum, angular_velocity, gravity, grain_radius, options):
    if isinstance(position, (list, tuple)):
        frames = [np.asarray(p, float) for p in position]
    else:
        position = np.asarray(position, float)
        frames = list(position) if position.ndim == 3 else [position]
    if isinstance(radius, (list, tuple)) or np.ndim(radius) == 2:
        radii = [np.asarray(r, float) for r in radius]
    else:
        radii = [np.asarray(radius, float)] * len(frames)
    if len(radii) != len(frames):
        raise ValueError(f"{len(frames)} snapshots of positions but {len(radii)} of radii")
    if grain_radius is None:
        grain_radius = float(np.mean(np.concatenate([np.ravel(r) for r in radii])))
    acc = SurfaceAccumulator(drum, gravity, angular_velocity, grain_radius, **options)
    for p, r in zip(frames, radii):
        acc.add(p, r)
    return acc


def surface_angle(position, radius, drum: Drum, angular_velocity: float, gravity=(0.0, 0.0, -9.81),
                  grain_radius: float | None = None, **options) -> float:
    """Free-surface angle [deg] of :class:`SurfaceAccumulator` for one snapshot
    (``position`` (N, 3)) or the time average of several (``position`` (T, N, 3) or a
    list of (N_t, 3); ``radius`` one value, (N,), or one per snapshot). ``grain_radius`` defaults to the mean radius;
    ``options`` are the accumulator's keywords (``cell``, ``wall_margin``, ``central``...)."""
    return _accumulate(position, radius, drum, angular_velocity, gravity, grain_radius, options).angle()


def principal_angle(position, radius, drum: Drum, angular_velocity: float, gravity=(0.0, 0.0, -9.81),
                    grain_radius: float | None = None, **options) -> float:
    """Principal-axis angle [deg] of :class:`SurfaceAccumulator`, arguments as :func:`surface_angle`."""
    return _accumulate(position, radius, drum, angular_velocity, gravity, grain_radius,
                       options).principal_angle()


def slice_angles(position, radius, drum: Drum, angular_velocity: float, gravity=(0.0, 0.0, -9.81),
                 grain_radius: float | None = None, **options):
    """``(z, angle)`` per axial slice of :class:`SurfaceAccumulator`, arguments as
    :func:`surface_angle` (``slice_width`` among the options)."""
    return _accumulate(position, radius, drum, angular_velocity, gravity, grain_radius,
                       options).slice_angles()
