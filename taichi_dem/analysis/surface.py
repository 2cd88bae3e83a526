"""The time-averaged cross-section of a drum's bed: its free surface, principal axis and
per-slice angles (:class:`SurfaceAccumulator`; frame and sign conventions as in
:mod:`taichi_dem.analysis.flow`)."""
from __future__ import annotations

import math

import numpy as np

from ..core.arguments import positive
from ..walls.plane_and_drum import drum_frame
from ..walls.plane_and_drum import Drum
from .statistics import BlockAverage


# --------------------------------------------------------------------------------------------
# time-averaged cross-section


def _disc_quadrature(k: int = 6):
    """Points (x, y) in the unit disc and weights summing to 1: the projection of a unit
    sphere's volume onto a plane (midpoint rule on a k x k grid, weight = chord length)."""
    u = -1.0 + (np.arange(k) + 0.5) * 2.0 / k
    x, y = (a.ravel() for a in np.meshgrid(u, u, indexing="ij"))
    rho2 = x**2 + y**2
    inside = rho2 < 1.0
    w = np.sqrt(1.0 - rho2[inside])
    return x[inside], y[inside], w / w.sum()


_QX, _QY, _QW = _disc_quadrature()


class SurfaceAccumulator:
    """Time-averaged cross-section of a drum's bed, fed one snapshot at a time.

    ``acc = SurfaceAccumulator(drum, gravity, angular_velocity, grain_radius)``,
    then ``acc.add(position, radius)`` for every snapshot (under 1 ms for 1000
    grains), then ``acc.angle()``, ``acc.principal_angle()``,
    ``acc.slice_angles()``, ``acc.block_average(...)``.

    Solid fraction: the cross-section (``h`` horizontal, ``v`` up, about the
    drum axis) is a square grid of cells of side ``cell`` (default: the grain
    radius). Each grain deposits its volume into the cells under its
    projection, spread over its projected disc with the weight of the chord
    through the sphere (a 32-point quadrature), so a cell gets the grains'
    volume inside the prism it spans along the axis; divided by the prism's
    volume and averaged over the snapshots, this is the solid fraction
    ``phi(h, v)``. Grains whose centres lie within ``wall_margin`` of an end
    wall (default two diameters, ``4 grain_radius``, at most a quarter of the
    drum's length; zero without end walls,
    where the axis is taken as periodic with period ``drum.length``) are left
    out of the surface and principal-axis measures.

    Free surface (:meth:`angle`): the iso-line where ``phi`` falls to half the
    bulk value ``phi_b``. In each column of cells the bed is the run of cells
    with ``phi >= phi_b / 2`` that starts at the bottom shell (within two
    diameters and a cell of it), gaps shorter than a grain diameter closed
    (holes of a thin slab or of few snapshots); its top, linearly
    interpolated between the last cell above and the first below the
    threshold, is the surface height, so grains in flight or lifted along the
    shell above a gap do not count. ``phi_b`` is first the 75th percentile of
    the occupied cells, then the median of the cells more than two diameters
    below the fitted surface and inside the shell. A least-squares line
    ``v = a h + b`` is fitted to the surface points whose ``h`` lies in the
    central ``central`` fraction (default 0.6) of the chord where the line
    meets the shell (three passes, the first over the extent of the surface
    points). The angle is ``atan(-s a)``, ``s`` the sign of the rotation, as
    in :func:`angle_of_repose`. NaN with fewer than 3 surface points.

    Principal axis (:meth:`principal_angle`): the volume-weighted covariance
    of the ``(h, v)`` positions of the grains clear of the end walls, pooled
    over all snapshots; the angle of its major axis, same sign convention. For
    a flat surface the bed is a circular segment whose major axis is parallel
    to the chord, at any fill (near a full drum the two axes become equal and
    the angle ill-defined); a curved (S-shaped) surface gives its mean
    inclination, and lifted grains bias it. Each snapshot's own principal
    angle is kept in ``principal_series`` (for :func:`block_average` and
    :func:`autocorrelation_time`).

    Axial slices (:meth:`slice_angles`): the length is cut into the fewest
    equal slices no wider than ``slice_width`` (default two diameters); each
    slice's own solid fraction (all grains, by centre) gives a surface angle
    as above.

    Memory stays bounded: snapshots are summed into at most ``max_chunks``
    chunks of consecutive snapshots (the chunk length doubles as needed),
    from which :meth:`block_average` forms its blocks.
    """

    def __init__(self, drum: Drum, gravity, angular_velocity: float, grain_radius: float, *,
                 cell: float | None = None, wall_margin: float | None = None,
                 slice_width: float | None = None, central: float = 0.6, max_chunks: int = 64):
        self.drum = drum
        self.grain_radius = positive("grain_radius", grain_radius)
        self.sign = 1.0 if angular_velocity >= 0 else -1.0
        self.axis, self.up, self.horizontal = drum_frame(drum.axis, gravity)
        self.center = np.asarray(drum.center, float)
        self.cell = positive("cell", cell if cell is not None else grain_radius)
        if not 0.0 < central <= 1.0:
            raise ValueError(f"central must be in (0, 1], got {central!r}")
        self.central = float(central)
        half = drum.length / 2
        if wall_margin is None:     # 2 diameters, but never more than a quarter of a short drum
            wall_margin = min(4.0 * grain_radius, drum.length / 4) if drum.end_walls else 0.0
        self.wall_margin = float(wall_margin) if drum.end_walls else 0.0
        if self.wall_margin < 0 or self.wall_margin >= half:
            raise ValueError(f"wall_margin {self.wall_margin} m leaves nothing of a drum of length "
                             f"{drum.length} m; pass a smaller wall_margin")
        self.interior_length = drum.length - 2.0 * self.wall_margin
        width = positive("slice_width", slice_width if slice_width is not None else 4.0 * grain_radius)
        self.n_slices = max(1, int(math.ceil(drum.length / width - 1e-9)))
        self.slice_length = drum.length / self.n_slices
        self.slice_centers = -half + (np.arange(self.n_slices) + 0.5) * self.slice_length
        self.n = int(math.ceil(2.0 * drum.radius / self.cell))
        self.origin = -0.5 * self.n * self.cell
        self.cell_centers = self.origin + (np.arange(self.n) + 0.5) * self.cell
        self.max_chunks = max(2, int(max_chunks))
        self._chunks = []            # [interior grid, slice grids, moments (6,), count]
        self._chunk_size = 1
        self.count = 0
        self.principal_series = []

    # -- feeding ------------------------------------------------------------------------------

    def add(self, position, radius) -> None:
        """Add one snapshot: grain centres (N, 3) [m] and radii (N,) or one radius [m]."""
        position = np.asarray(position, float).reshape(-1, 3)
        radius = np.broadcast_to(np.asarray(radius, float), (len(position),))
        rel = position - self.center
        h, v, z = rel @ self.horizontal, rel @ self.up, rel @ self.axis
        half = self.drum.length / 2
        if self.drum.end_walls:
            interior = np.abs(z) <= half - self.wall_margin
        else:
            z = np.mod(z + half, self.drum.length) - half
            interior = np.ones(len(z), bool)
        volume = (4.0 / 3.0 * math.pi) * radius**3
        n = self.n
        ih = np.clip(np.floor((h[:, None] + radius[:, None] * _QX - self.origin) / self.cell), 0, n - 1)
        iv = np.clip(np.floor((v[:, None] + radius[:, None] * _QY - self.origin) / self.cell), 0, n - 1)
        flat = (ih * n + iv).astype(np.intp)
        weight = volume[:, None] * _QW
        grid = np.bincount(flat[interior].ravel(), weight[interior].ravel(), minlength=n * n)
        k = np.clip(np.floor((z + half) / self.slice_length), 0, self.n_slices - 1).astype(np.intp)
        slices = np.bincount((flat + (k * n * n)[:, None]).ravel(), weight.ravel(),
                             minlength=self.n_slices * n * n)
        w, hi, vi = volume[interior], h[interior], v[interior]
        moments = np.array([w.sum(), w @ hi, w @ vi, w @ (hi * hi), w @ (hi * vi), w @ (vi * vi)])
        self.principal_series.append(self._principal(moments))
        self._push(grid, slices, moments)

    def _push(self, grid, slices, moments):
        self.count += 1
        if self._chunks and self._chunks[-1][3] < self._chunk_size:
            c = self._chunks[-1]
            c[0] += grid
            c[1] += slices
            c[2] += moments
            c[3] += 1
            return
        self._chunks.append([grid, slices, moments, 1])
        if len(self._chunks) > self.max_chunks:
            merged = []
            for a in range(0, len(self._chunks), 2):
                pair = self._chunks[a:a + 2]
                merged.append([sum(c[i] for c in pair) for i in range(4)])
            self._chunks = merged
            self._chunk_size *= 2

    # -- results ------------------------------------------------------------------------------

    def _sum(self, chunks):
        return [sum(c[i] for c in chunks) for i in range(4)]

    def solid_fraction(self):
        """``(cell_centers, phi)``: the cells' centre coordinates along ``h`` and ``v`` [m]
        (the same for both) and the time-averaged solid fraction ``phi[h index, v index]``
        of the grains clear of the end walls."""
        self._need()
        grid, _, _, count = self._sum(self._chunks)
        return self.cell_centers, self._phi(grid, self.interior_length, count)

    def surface_profile(self):
        """``(h, v)`` [m]: the free-surface points (one per column of cells) of the
        time-averaged solid fraction, and ``(a, b)`` of the fitted line ``v = a h + b``."""
        _, phi = self.solid_fraction()
        h, v, _, line = self._surface(phi)
        return h, v, line

    def angle(self) -> float:
        """Angle [deg] of the free surface of the time-averaged solid fraction (see the class)."""
        _, phi = self.solid_fraction()
        return self._surface(phi)[2]

    def principal_angle(self) -> float:
        """Angle [deg] of the major axis of the bed's cross-section, pooled over snapshots."""
        self._need()
        return self._principal(self._sum(self._chunks)[2])

    def slice_angles(self):
        """``(z, angle)``: the centres of the axial slices [m, along the axis from the drum
        centre] and each slice's free-surface angle [deg] (NaN where none is found)."""
        self._need()
        _, slices, _, count = self._sum(self._chunks)
        return self.slice_centers.copy(), self._slice_angles(slices, count)

    def block_average(self, n_blocks: int = 10, method: str = "surface") -> BlockAverage:
        """Mean and standard error of ``method`` (``"surface"``: :meth:`angle`;
        ``"principal"``: :meth:`principal_angle`) over ``n_blocks`` blocks of consecutive
        snapshots, each block's measure taken from its own time average.

        Blocks are whole chunks (see the class), as equal as the chunks allow (they
        differ by at most one chunk, the last chunk may be partial); with fewer chunks
        than ``n_blocks``, one block per chunk. Each block should span several
        correlation times of the bed: ``autocorrelation_time(acc.principal_series)``
        gives it in snapshots, and ``block_length`` in the result is the mean number
        of snapshots per block.
        """
        self._need()
        if method not in ("surface", "principal"):
            raise ValueError(f"method must be 'surface' or 'principal', got {method!r}")
        m = max(1, min(int(n_blocks), len(self._chunks)))
        values = []
        for group in np.array_split(np.arange(len(self._chunks)), m):
            grid, _, moments, count = self._sum([self._chunks[i] for i in group])
            if method == "surface":
                values.append(self._surface(self._phi(grid, self.interior_length, count))[2])
            else:
                values.append(self._principal(moments))
        values = np.asarray(values)
        values = values[np.isfinite(values)]
        if len(values) < 2:
            mean = float(values.mean()) if len(values) else float("nan")
            return BlockAverage(mean, float("nan"), len(values), self.count // m)
        return BlockAverage(float(values.mean()), float(values.std(ddof=1) / math.sqrt(len(values))),
                            len(values), self.count // m)

    # -- the measures -------------------------------------------------------------------------

    def _need(self):
        if not self._chunks:
            raise ValueError("no snapshot added yet")

    def _phi(self, grid, length, count):
        return grid.reshape(self.n, self.n) / (self.cell**2 * length * count)

    def _angle(self, slope):
        return math.degrees(math.atan(-self.sign * slope))

    def _principal(self, m) -> float:
        w = m[0]
        if w <= 0:
            return float("nan")
        mh, mv = m[1] / w, m[2] / w
        chh, chv, cvv = m[3] / w - mh * mh, m[4] / w - mh * mv, m[5] / w - mv * mv
        theta = 0.5 * math.atan2(2.0 * chv, chh - cvv)          # major axis, in (-pi/2, pi/2]
        return -self.sign * math.degrees(theta) if abs(theta) < math.pi / 2 else 90.0

    def _slice_angles(self, slices, count):
        grids = slices.reshape(self.n_slices, self.n, self.n)
        return np.array([self._surface(self._phi(g, self.slice_length, count))[2] for g in grids])

    def _columns(self, phi, threshold):
        """Surface height in each column: the top of the run of cells >= threshold that
        starts at the bottom shell. Returns (h, v) of the columns that have one."""
        n, c, rd = self.n, self.cell_centers, self.drum.radius
        full = phi >= threshold
        # close gaps shorter than a grain diameter (holes in a thin slab, a few snapshots)
        k = max(1, int(math.ceil(2.0 * self.grain_radius / self.cell)))
        run = np.concatenate([np.zeros((n, 1), np.intp), np.cumsum(full, axis=1)], axis=1)
        j = np.arange(n)
        below = run[:, j] - run[:, np.maximum(j - k, 0)] > 0            # a full cell in [j-k, j)
        above = run[:, np.minimum(j + k + 1, n)] - run[:, j + 1] > 0      # a full cell in (j, j+k]
        full = full | (below & above)
        bottom = -np.sqrt(np.maximum(rd**2 - c**2, 0.0))
        first = np.argmax(full, axis=1)
        ok = full.any(axis=1) & (c[first] <= bottom + 4.0 * self.grain_radius + self.cell)
        after = ~full & (np.arange(n)[None, :] > first[:, None])
        nxt = np.argmax(after, axis=1)
        ok &= after.any(axis=1)
        cols = np.nonzero(ok)[0]
        top, nxt = nxt[cols] - 1, nxt[cols]
        p_top, p_next = phi[cols, top], phi[cols, nxt]
        v = c[top] + (p_top - threshold) / (p_top - p_next) * self.cell
        return c[cols], v

    def _fit(self, h, v):
        """Line ``v = a h + b`` over the central part of the chord; NaNs when it fails."""
        if len(h) < 3:
            return float("nan"), float("nan")
        lo, hi = h.min(), h.max()
        a = b = float("nan")
        for _ in range(3):
            mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
            sel = np.abs(h - mid) <= self.central * half + 1e-12
            if sel.sum() < 3:
                return float("nan"), float("nan")
            a, b = np.polyfit(h[sel], v[sel], 1)
            # where the line meets the shell: (1 + a^2) h^2 + 2 a b h + b^2 - R^2 = 0
            q = (a * b) ** 2 - (1 + a * a) * (b * b - self.drum.radius**2)
            if q <= 0:
                break
            lo, hi = (-a * b - math.sqrt(q)) / (1 + a * a), (-a * b + math.sqrt(q)) / (1 + a * a)
        return float(a), float(b)

    def _surface(self, phi):
        """(h, v, angle, (a, b)) of the half-bulk iso-line of ``phi``."""
        nan = float("nan")
        occupied = phi[phi > 0.05 * phi.max()] if phi.max() > 0 else phi[:0]
        if len(occupied) < 3:
            return np.empty(0), np.empty(0), nan, (nan, nan)
        bulk = float(np.percentile(occupied, 75))
        h, v = self._columns(phi, 0.5 * bulk)
        a, b = self._fit(h, v)
        if math.isfinite(a):
            hh, vv = np.meshgrid(self.cell_centers, self.cell_centers, indexing="ij")
            d = 4.0 * self.grain_radius
            deep = ((a * hh + b - vv) / math.hypot(1.0, a) > d) & (np.hypot(hh, vv) < self.drum.radius - d)
            if deep.sum() >= 10:
                bulk = float(np.median(phi[deep]))
                h, v = self._columns(phi, 0.5 * bulk)
                a, b = self._fit(h, v)
        angle = self._angle(a) if math.isfinite(a) else nan
        return h, v, angle, (a, b)
