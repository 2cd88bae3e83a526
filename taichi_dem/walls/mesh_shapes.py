"""Generated triangle meshes for mesh walls: a closed drum, and one with lifters.

Pure numpy. Each function returns ``(vertices, faces)``: float64 (V, 3) [m]
and int64 (F, 3), vertices shared between faces, faces wound so that their
right-hand normals point into the grain space (towards the drum's axis on
the shell, into the drum on the end caps, out of each lifter bar).

Polygon radius: the shell is a regular ``segments``-gon prism whose vertices
lie at ``R = 2 r / (1 + cos(pi / segments))`` (see :func:`vertex_radius`):
the vertices sit ``e`` outside the analytic radius ``r`` and the middles of
the flats ``e`` inside it, ``e = r tan^2(pi / (2 segments))``, the smallest
largest radial error any ``segments``-gon can have (half that of a polygon
inscribed in, or circumscribed about, the circle). For r = 25 mm and 64
segments, e = 15 um, 1.5 % of a 1 mm grain radius.

Angles are measured about ``axis`` from a fixed perpendicular ``e1`` (for
``axis = (0, 0, 1)``: from +x towards +y); vertex ``k`` of a ring and lifter
``k`` are at ``2 pi k / segments`` and ``2 pi k / lifters``.
"""
import math

import numpy as np

from ..core import arguments


def vertex_radius(radius, segments):
    """Distance [m] of the shell's vertices from the axis for a drum of ``radius``."""
    return 2.0 * radius / (1.0 + math.cos(math.pi / segments))


def _frame(axis):
    """Orthonormal (e1, e2, a) with e1 x e2 = a, for a unit ``axis``; e1 from the
    coordinate axis least aligned with ``axis`` (the first such)."""
    a = np.asarray(axis, dtype=np.float64)
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    e1 = helper - (helper @ a) * a            # axis z: e1 = +x, e2 = +y
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1), a


def _common(radius, length, segments, center, axis):
    radius = arguments.positive("radius", radius)
    length = arguments.positive("length", length)
    segments = arguments.count("segments", segments)
    if segments < 3:
        raise ValueError(f"segments must be >= 3, got {segments}")
    center = np.array(arguments.finite_vector("center", center))
    return radius, length, segments, center, _frame(arguments.unit_vector("axis", axis))


def _to_world(local, center, frame):
    """Local (x along e1, y along e2, z along axis) -> world coordinates."""
    e1, e2, a = frame
    return center + local[:, :1] * e1 + local[:, 1:2] * e2 + local[:, 2:] * a


def _cylinder_local(radius, length, segments, end_caps):
    n = segments
    big = vertex_radius(radius, n)
    theta = 2.0 * np.pi * np.arange(n) / n
    ring = np.column_stack([big * np.cos(theta), big * np.sin(theta)])
    z = np.full((n, 1), 0.5 * length)
    verts = [np.hstack([ring, -z]), np.hstack([ring, z])]       # bottom 0..n-1, top n..2n-1
    k = np.arange(n)
    k1 = (k + 1) % n
    b0, b1, t0, t1 = k, k1, k + n, k1 + n
    # shell quad (b0, b1, t1, t0) wound clockwise seen from outside: normals inward
    faces = [np.column_stack([b0, t1, b1]), np.column_stack([b0, t0, t1])]
    if end_caps:
        verts.append([[0.0, 0.0, -0.5 * length], [0.0, 0.0, 0.5 * length]])
        cb, ct = np.full(n, 2 * n), np.full(n, 2 * n + 1)
        faces += [np.column_stack([cb, b0, b1]),                  # bottom cap: normal +axis
                  np.column_stack([ct, t1, t0])]                  # top cap: normal -axis
    return np.vstack(verts), np.vstack(faces)


def cylinder(radius, length, segments=64, end_caps=True, center=(0.0, 0.0, 0.0),
             axis=(0.0, 0.0, 1.0)):
    """A drum: closed polygonal cylinder with normals pointing into it.

    ``radius`` [m] of the analytic drum it stands for (vertices at
    :func:`vertex_radius`), ``length`` [m] along ``axis`` (unit-normalised),
    centred on ``center`` [m]. ``segments`` >= 3 flats around. The shell has
    ``2 segments`` triangles on ``2 segments`` vertices; ``end_caps`` adds a
    fan of ``segments`` triangles per end about a centre vertex, giving a
    closed, watertight mesh: V = 2 segments + 2, F = 4 segments.
    """
    radius, length, segments, center, frame = _common(radius, length, segments, center, axis)
    if not isinstance(end_caps, (bool, np.bool_)):
        raise TypeError(f"end_caps must be True or False, got {end_caps!r}")
    local, faces = _cylinder_local(radius, length, segments, bool(end_caps))
    return _to_world(local, center, frame), faces.astype(np.int64)


# A unit box [0,1]^3: corners by bit pattern (x, y, z) and 12 outward-wound triangles.
_BOX_CORNERS = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float)
_BOX_FACES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6],      # z = 0, z = 1
                       [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],      # y = 0, y = 1
                       [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])     # x = 0, x = 1


def drum_with_lifters(radius, length, segments=64, lifters=6, *, lifter_height, lifter_width,
                      center=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0)):
    """A closed drum (see :func:`cylinder`) with ``lifters`` rectangular bars inside.

    ``lifter_height`` and ``lifter_width`` [m] are keyword-only and required.

    Bar ``k`` is centred on the direction ``u_k`` at angle ``2 pi k / lifters``.
    Its inner face, normal ``-u_k``, lies at ``radius - lifter_height`` [m]
    from the axis (the drum's innermost point) and spans ``lifter_width`` [m]
    across. Each bar is a separate closed box (8 vertices, 12 outward-wound
    triangles) that crosses the shell: it reaches out to ``vertex_radius +
    lifter_height / 10`` and past each end cap by ``lifter_height / 10``, so its outer
    and end faces lie outside the drum, the shell and caps under it are
    hidden inside it, and no face of a bar lies in the plane of a shell or
    cap face. Grains only ever see the bar's inner and side faces.
    V = 2 segments + 2 + 8 lifters, F = 4 segments + 12 lifters.
    ValueError when a bar would not reach out of the shell across its whole
    width, or two bars would overlap.
    """
    radius, length, segments, center, frame = _common(radius, length, segments, center, axis)
    lifters = arguments.count("lifters", lifters)
    if lifters < 1:
        raise ValueError(f"lifters must be >= 1 (use cylinder() for a bare drum), got {lifters}")
    height = arguments.positive("lifter_height", lifter_height)
    width = arguments.positive("lifter_width", lifter_width)
    inner = radius - height
    big = vertex_radius(radius, segments)
    if inner <= 0.0:
        raise ValueError(f"lifter_height must be < radius = {radius!r}, got {height!r}")
    if math.hypot(inner, 0.5 * width) >= big * math.cos(math.pi / segments):
        raise ValueError(f"lifter_height {height!r} is too small for lifter_width {width!r}: the "
                         f"bar's inner face must lie inside the {segments}-segment shell "
                         f"(flats at {big * math.cos(math.pi / segments)!r} m from the axis)")
    if math.atan2(0.5 * width, inner) >= math.pi / lifters:
        raise ValueError(f"lifter_width {width!r} is too large: {lifters} bars of this width "
                         f"would overlap at {inner!r} m from the axis")
    local, faces = _cylinder_local(radius, length, segments, True)
    overhang = 0.1 * height       # out of the drum, past the shell and the caps (drawn, never touched)
    outer = big + overhang
    size = np.array([outer - inner, width, length + 2.0 * overhang])
    base = _BOX_CORNERS * size + [inner, -0.5 * width, -0.5 * length - overhang]
    verts, tris = [local], [faces]
    for k in range(lifters):
        phi = 2.0 * math.pi * k / lifters
        c, s = math.cos(phi), math.sin(phi)
        rotated = base @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        tris.append(_BOX_FACES + sum(len(x) for x in verts))
        verts.append(rotated)
    return _to_world(np.vstack(verts), center, frame), np.vstack(tris).astype(np.int64)
