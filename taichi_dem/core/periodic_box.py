"""Periodic boundaries along coordinate axes: wrapping and the minimum image.

``periodic`` is a dict such as ``{"x": (0.0, 0.022)}``: along each named
axis, positions are wrapped into ``[lo, hi)`` after every update and
separations use the minimum image. Contacts across the boundary keep their
history, since contacts are tracked by grain index, not by position.
"""
from __future__ import annotations

import math

import taichi as ti

from .arguments import real

AXES = ("x", "y", "z")


def parse_periodic(periodic) -> tuple:
    """Validate ``periodic``; return ((flag_x, flag_y, flag_z), lo, length)."""
    flags = [False, False, False]
    lo = [0.0, 0.0, 0.0]
    length = [1.0, 1.0, 1.0]
    if periodic is None:
        return tuple(flags), tuple(lo), tuple(length)
    if not isinstance(periodic, dict):
        raise TypeError(f"periodic must be None or a dict like {{'x': (lo, hi)}}, got {periodic!r}")
    for axis, bounds in periodic.items():
        if axis not in AXES:
            raise ValueError(f"periodic axis must be one of {AXES}, got {axis!r}")
        try:
            a, b = bounds
        except (TypeError, ValueError):
            raise TypeError(f"periodic[{axis!r}] must be a pair (lo, hi), got {bounds!r}") from None
        a, b = real(f"periodic[{axis!r}][0]", a), real(f"periodic[{axis!r}][1]", b)
        if not b > a:
            raise ValueError(f"periodic[{axis!r}] needs hi > lo, got ({a}, {b})")
        k = AXES.index(axis)
        flags[k], lo[k], length[k] = True, a, b - a
    return tuple(flags), tuple(lo), tuple(length)


@ti.data_oriented
class Periodic:
    """Compile-time axis flags and run-time box fields (lo [m], length [m])."""

    def __init__(self, group, periodic, real_type, origin=(0.0, 0.0, 0.0)):
        self.flags, lo, self.length_values = parse_periodic(periodic)
        # the box's lower corner relative to the simulation's origin
        self.lo_values = tuple(lo[a] - float(origin[a]) if self.flags[a] else 0.0 for a in range(3))
        self.any = any(self.flags)
        self.lo = group.vector(real_type) if self.any else None
        self.length = group.vector(real_type) if self.any else None

    def load(self):
        if self.any:
            self.lo[None] = self.lo_values
            self.length[None] = self.length_values

    def cells_along(self, axis: int, cell_size: float) -> int:
        """Number of grid cells tiling a periodic axis (each at least ``cell_size``)."""
        return max(int(math.floor(self.length_values[axis] / cell_size)), 1)

    @ti.func
    def min_image(self, d):
        """Separation ``d`` [m] of two wrapped positions brought to its nearest image.

        Both positions lie in the box, so ``|d| < length`` and one shift is enough.
        """
        if ti.static(self.any):
            for a in ti.static(range(3)):
                if ti.static(self.flags[a]):
                    length = self.length[None][a]
                    if d[a] > 0.5 * length:
                        d[a] -= length
                    elif d[a] < -0.5 * length:
                        d[a] += length
        return d

    @ti.func
    def wrap(self, r):
        """Position ``r`` [m] wrapped into the box along the periodic axes."""
        if ti.static(self.any):
            for a in ti.static(range(3)):
                if ti.static(self.flags[a]):
                    lo = self.lo[None][a]
                    length = self.length[None][a]
                    r[a] -= length * ti.floor((r[a] - lo) / length)
        return r
