"""A perspective camera that frames a drum or any box of the scene, and its projection to pixels."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..walls.plane_and_drum import drum_frame
from ..walls.plane_and_drum import Drum


@dataclasses.dataclass(frozen=True)
class DrumCamera:
    """Pinhole camera; ``fov`` is the vertical field of view [degrees].

    Screen right is ``forward x up``; images have row 0 at the top.
    """

    eye: tuple
    target: tuple
    up: tuple
    fov: float
    width: int
    height: int

    @classmethod
    def along_axis(cls, drum: Drum, gravity=(0.0, 0.0, -9.81), width=800, height=600,
                   fov=40.0, margin=1.12) -> "DrumCamera":
        """Look along ``+axis`` at the drum centre, gravity down the image, drum filling the view."""
        axis, up, _ = drum_frame(drum.axis, gravity)
        half = math.tan(math.radians(fov) / 2)
        distance = margin * drum.radius / (half * min(1.0, width / height)) + drum.length / 2
        centre = np.asarray(drum.center, float)
        return cls(tuple(centre - distance * axis), tuple(centre), tuple(up), fov, int(width), int(height))

    @classmethod
    def framing(cls, lo, hi, view=(0.0, 1.0, 0.0), gravity=(0.0, 0.0, -9.81), width=800, height=600,
                fov=40.0, margin=1.12) -> "DrumCamera":
        """Look along ``view`` at the centre of the box ``[lo, hi]`` [m] (any scene: the grains'
        extent, a wall's neighbourhood), gravity down the image, the box filling the view."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo)) or not np.all(np.isfinite(hi)):
            raise ValueError("lo and hi must be finite 3-vectors [m]")
        if np.any(hi < lo):
            raise ValueError(f"the box needs hi >= lo on every axis, got lo {lo.tolist()}, hi {hi.tolist()}")
        view = np.asarray(view, float)
        if view.shape != (3,) or not np.linalg.norm(view) > 0:
            raise ValueError(f"view must be a non-zero 3-vector, got {view.tolist()}")
        forward, up, right = drum_frame(view / np.linalg.norm(view), gravity)
        centre, half_box = (lo + hi) / 2, (hi - lo) / 2
        half_up, half_right, half_depth = (float(np.abs(a) @ half_box) for a in (up, right, forward))
        half = math.tan(math.radians(fov) / 2)
        distance = margin * max(half_up / half, half_right / (half * width / height), 1e-12) + half_depth
        return cls(tuple(centre - distance * forward), tuple(centre), tuple(up), fov, int(width), int(height))

    @classmethod
    def for_scene(cls, sim, view=None, width=800, height=600, fov=40.0, margin=1.12,
                  grains=None) -> "DrumCamera":
        """Frame any scene: the box of the grains (as they are now, or ``grains`` = (centres
        (N, 3), radii (N,)) [m]) and of every wall with an extent (a drum, a mesh:
        ``wall.bounds()``; planes have none), gravity down the image. ``view`` [3-vector]:
        where to look; default along the first wall axis (a drum's, a mesh's or a turning
        plane's) that is not along gravity, else along +y (or +x when gravity is along y)."""
        if grains is None:
            snap = sim.snapshot()
            grains = (snap["position"], snap["radius"])
        position, radius = np.asarray(grains[0], float), np.asarray(grains[1], float)
        boxes = [(position - radius[:, None], position + radius[:, None])]
        boxes += [b for b in (w.bounds() for w in sim.walls) if b is not None]
        boxes = [(np.atleast_2d(lo), np.atleast_2d(hi)) for lo, hi in boxes if np.size(lo)]
        if not boxes:
            raise ValueError("the scene has no grains and no wall with an extent to frame")
        lo = np.min(np.concatenate([b[0] for b in boxes]), axis=0)
        hi = np.max(np.concatenate([b[1] for b in boxes]), axis=0)
        gravity = sim.effects.gravity if sim.effects.gravity is not None else (0.0, 0.0, -1.0)
        if view is None:
            view = next((w.axis for w in sim.walls if getattr(w, "axis", None) is not None and
                         np.linalg.norm(np.cross(w.axis, gravity)) > 1e-6 * np.linalg.norm(gravity)), None)
        if view is None:
            g = np.asarray(gravity, float) / np.linalg.norm(gravity)
            view = (0.0, 1.0, 0.0) if abs(g[1]) < 0.9 else (1.0, 0.0, 0.0)
        return cls.framing(lo, hi, view=view, gravity=gravity, width=width, height=height, fov=fov,
                           margin=margin)

    def basis(self):
        """(right, up, forward) unit vectors of the camera."""
        f = np.asarray(self.target, float) - np.asarray(self.eye, float)
        f /= np.linalg.norm(f)
        r = np.cross(f, np.asarray(self.up, float))
        r /= np.linalg.norm(r)
        return r, np.cross(r, f), f

    def project(self, points) -> np.ndarray:
        """(N, 3) world points [m] -> (N, 3): pixel column, pixel row, depth [m]."""
        r, u, f = self.basis()
        rel = np.atleast_2d(np.asarray(points, float)) - np.asarray(self.eye, float)
        depth = rel @ f
        half = math.tan(math.radians(self.fov) / 2)
        aspect = self.width / self.height
        x_ndc = (rel @ r) / (depth * half * aspect)
        y_ndc = (rel @ u) / (depth * half)
        return np.stack([(x_ndc + 1) / 2 * self.width, (1 - y_ndc) / 2 * self.height, depth], axis=1)

    def pixels_per_metre(self, depth) -> np.ndarray:
        """Scale [px/m] of a length normal to the view at ``depth`` [m]."""
        return self.height / (2 * math.tan(math.radians(self.fov) / 2) * np.asarray(depth, float))


def rim_points(drum: Drum, angle: float, segments: int = 96, spokes: int = 4):
    """Polylines of the drum outline at its near end: the rim circle and rotating spokes.

    Returns (circle (segments+1, 3), ticks (spokes, 2, 3)) in world coordinates;
    the ticks run from 0.9 R_d to R_d at ``angle + 2 pi k / spokes`` so the
    drum's rotation shows.
    """
    axis = np.asarray(drum.axis, float)
    a = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(axis, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    near = np.asarray(drum.center, float) - axis * drum.length / 2
    t = np.linspace(0, 2 * math.pi, segments + 1)
    circle = near + drum.radius * (np.cos(t)[:, None] * a + np.sin(t)[:, None] * b)
    phi = angle + 2 * math.pi * np.arange(spokes) / spokes
    direction = np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b
    ticks = np.stack([near + 0.9 * drum.radius * direction, near + drum.radius * direction], axis=1)
    return circle, ticks


def outline_edges(wall, crease_deg: float = 30.0) -> tuple:
    """Vertex pairs ``(a, b)`` of a mesh wall's outline: its boundary edges and the edges whose
    faces meet at more than ``crease_deg`` (a drum's rims, a lifter's corners; not the flats
    of a triangulated cylinder)."""
    from ..walls.mesh_topology import topology
    top = topology(np.asarray(wall.vertices) - np.asarray(wall.center), wall.faces)
    start, slot = top["edge_face_start"], top["edge_face_slot"]
    faces_of = np.split(slot // 3, start[1:-1])
    normal = top["face_normal"]
    keep = [len(f) != 2 or normal[f[0]] @ normal[f[1]] < np.cos(np.radians(crease_deg)) for f in faces_of]
    return top["edge_a"][keep], top["edge_b"][keep]


def mesh_outline(wall, angle: float, edges=None) -> np.ndarray:
    """Segments (M, 2, 3) [m] of a mesh wall's outline (``edges``: its ``outline_edges``,
    found here if not given), the wall turned by ``angle`` [rad]."""
    a, b = outline_edges(wall) if edges is None else edges
    x = np.asarray(wall.vertices) - np.asarray(wall.center)
    k = np.asarray(wall.axis, float)
    c, s_ = np.cos(angle), np.sin(angle)
    turned = x * c + np.cross(k, x) * s_ + np.outer(x @ k, k) * (1 - c) + np.asarray(wall.center)
    return np.stack([turned[a], turned[b]], axis=1)


Camera = DrumCamera     # the camera frames any scene (``framing``), not only drums
