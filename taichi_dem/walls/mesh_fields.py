"""The mesh walls on the device: their features, their triangle grid and their motion.

``MeshGeometry`` holds one :class:`~taichi_dem.walls.mesh_wall.MeshWall` in its own
frame (:mod:`taichi_dem.walls.mesh_topology`), static for the whole run; ``MeshSet``
holds every mesh of a simulation and their motion: the rotation centre, axis
and speed, and the angle and step of the last speed change (a step ``k``
steps after it sees the angle ``turn_angle + omega dt k``). A grain's
centre is turned into a mesh's frame, tested against the features there, and
the contact normal turned back.
"""

import numpy as np
import taichi as ti

from ..core import host_copies
from ..core.cell_hash import hash_cell
from ..core.field_groups import FieldGroup
from .mesh_topology import topology, triangle_grid
from .rotation_fields import Turning

N_FEATURES_PER_FACE = 7          # a face, its 3 edges, its 3 corners



@ti.func
def _from_point(r, radius, n_default):
    """Overlap and unit normal of a grain whose centre is ``r`` from the closest point."""
    dist = r.norm()
    n = n_default
    if dist > 0:
        n = r / dist
    return radius - dist, n


@ti.data_oriented
class MeshGeometry:
    """One mesh in its frame (vertices relative to its rotation centre at the start)."""

    def __init__(self, wall, cell: float, real):
        self.wall = wall
        self.real = real
        x = wall.vertices - np.asarray(wall.center)
        top = topology(x, wall.faces)
        grid = triangle_grid(x, wall.faces, cell)
        self.n_faces, self.n_edges, self.n_vertices = len(wall.faces), len(top["edge_a"]), len(x)
        self.n_features = self.n_faces + self.n_edges + self.n_vertices
        self.n_buckets = grid["n_buckets"]
        self.cell = cell
        dtype = np.float32 if real == ti.f32 else np.float64
        # one tree per array: on Vulkan, writing one field from the host has overwritten part
        # of another field of its tree (a vertex was found off by 6e-9 m)
        self._groups = []
        vector, scalar = self._own(FieldGroup.vector), self._own(FieldGroup.scalar)
        arrays = {
            "x": (vector(real, (len(x),)), x),                                      # [m]
            "face_vertex": (vector(ti.i32, (self.n_faces,)), wall.faces),
            "face_normal": (vector(real, (self.n_faces,)), top["face_normal"]),
            "face_edge": (vector(ti.i32, (self.n_faces,)), top["face_edge"]),
            "face_inward": (vector(real, (self.n_faces, 3)), top["face_inward"]),   # [m]
            "edge_a": (scalar(ti.i32, (self.n_edges,)), top["edge_a"]),
            "edge_b": (scalar(ti.i32, (self.n_edges,)), top["edge_b"]),
            "edge_dir": (vector(real, (self.n_edges,)), top["edge_dir"]),           # [m]
            "edge_len2": (scalar(real, (self.n_edges,)), top["edge_len2"]),         # [m^2]
            "edge_face_start": (scalar(ti.i32, (self.n_edges + 1,)), top["edge_face_start"]),
            "edge_face_slot": (scalar(ti.i32, (len(top["edge_face_slot"]),)), top["edge_face_slot"]),
            "vertex_edge_start": (scalar(ti.i32, (len(x) + 1,)), top["vertex_edge_start"]),
            "vertex_edge": (scalar(ti.i32, (len(top["vertex_edge"]),)), top["vertex_edge"]),
            "bucket_start": (scalar(ti.i32, (self.n_buckets + 1,)), grid["bucket_start"]),
            "entry_face": (scalar(ti.i32, (len(grid["entry_face"]),)), grid["entry_face"]),
            "entry_cell": (vector(ti.i32, (len(grid["entry_face"]),)), grid["entry_cell"]),
            "large_face": (scalar(ti.i32, (len(grid["large"]),)), grid["large"]),
        }
        self.n_large = len(grid["large"])           # faces left out of the grid
        writes = []
        for name, (field, values) in arrays.items():
            setattr(self, name, field)
            kind = dtype if field.dtype in (ti.f32, ti.f64) else np.int32
            values = np.ascontiguousarray(values, dtype=kind)
            if len(values) == 0:                 # an empty list is a field of one unused entry
                values = np.zeros((1,) + values.shape[1:], dtype=kind)
            writes.append((field, values))
        host_copies.write(writes)          # one kernel per element type, not one per array

    def _own(self, declare):
        """``declare`` (``FieldGroup.vector`` or ``.scalar``) making each field in a tree of its own."""
        def make(*args):
            group = FieldGroup()
            field = declare(group, *args)
            group.finalize()
            self._groups.append(group)
            return field
        return make

    def destroy(self):
        for group in self._groups:
            group.destroy()

    # ------------------------------------------------------------ the grid
    @ti.func
    def cell_of(self, c):
        return ti.cast(ti.floor(c / self.cell), ti.i32)

    @ti.func
    def hash(self, cell):
        return hash_cell(cell, self.n_buckets)

    # ------------------------------------------------------------ features
    @ti.func
    def side(self, f, k, c):
        """``(c - x_a) . inward[f, k]`` with ``a`` the lower vertex of the edge: > 0 on the
        face's side of its edge k. The face test and the edge test read this same number."""
        return (c - self.x[self.edge_a[self.face_edge[f][k]]]).dot(self.face_inward[f, k])

    @ti.func
    def along(self, e, c):
        """``(c - x_a) . (x_b - x_a)`` [m^2]: in (0, len2) over the edge's interior."""
        return (c - self.x[self.edge_a[e]]).dot(self.edge_dir[e])

    @ti.func
    def segment_distance(self, e, c):
        t = ti.min(ti.max(self.along(e, c) / self.edge_len2[e], 0.0), 1.0)
        return (c - self.x[self.edge_a[e]] - t * self.edge_dir[e]).norm()

    @ti.func
    def face_inside(self, f, c):
        return self.side(f, 0, c) > 0 and self.side(f, 1, c) > 0 and self.side(f, 2, c) > 0

    @ti.func
    def face_height(self, f, c):
        """Signed distance [m] of ``c`` from the face's plane, along its normal."""
        return (c - self.x[self.face_vertex[f][0]]).dot(self.face_normal[f])

    @ti.func
    def face_distance(self, f, c):
        """Distance [m] from ``c`` to the triangle ``f``."""
        d = ti.abs(self.face_height(f, c))
        if not self.face_inside(f, c):
            # one call per statement: ti.min of two ti.func calls crashes Taichi 1.7's CPU backend
            d = self.segment_distance(self.face_edge[f][0], c)
            for k in range(1, 3):
                d = ti.min(d, self.segment_distance(self.face_edge[f][k], c))
        return d

    @ti.func
    def feature_of_face(self, f, m):
        """Feature ``m`` (0..6) of face ``f``: the face, its edges, its corners."""
        feature = f
        if m >= 1 and m <= 3:
            feature = self.n_faces + self.face_edge[f][m - 1]
        elif m >= 4:
            feature = self.n_faces + self.n_edges + self.face_vertex[f][m - 4]
        return feature

    @ti.func
    def feature_distance(self, feature, c):
        """Distance [m] from ``c`` to the feature (the listing test: 1-Lipschitz in ``c``)."""
        d = ti.cast(0, self.real)
        if feature < self.n_faces:
            d = self.face_distance(feature, c)
        elif feature < self.n_faces + self.n_edges:
            d = self.segment_distance(feature - self.n_faces, c)
        else:
            d = (c - self.x[feature - self.n_faces - self.n_edges]).norm()
        return d

    @ti.func
    def feature_normal(self, feature, c):
        """Unit direction from the feature's closest point to ``c`` (whether or not that point
        is a local minimum): where a contact with the feature pushed last."""
        n = ti.Vector([0, 0, 1], dt=self.real)
        if feature < self.n_faces:
            n = self.face_normal[feature] * (1 if self.face_height(feature, c) >= 0 else -1)
        else:
            p = c * 0
            if feature < self.n_faces + self.n_edges:
                e = feature - self.n_faces
                t = ti.min(ti.max(self.along(e, c) / self.edge_len2[e], 0.0), 1.0)
                p = self.x[self.edge_a[e]] + t * self.edge_dir[e]
            else:
                p = self.x[feature - self.n_faces - self.n_edges]
            r = c - p
            dist = r.norm()
            if dist > 0:
                n = r / dist
        return n

    @ti.func
    def feature_contact(self, feature, c, radius):
        """``(delta, n)``: the overlap [m] of a grain (centre ``c`` in the mesh's frame) with
        the feature where its closest point is a local minimum of the distance to the
        surface, else ``delta <= 0``; ``n``: unit normal from the feature to the grain."""
        # the distance first: the region tests (which read the neighbours) only where it touches
        delta = ti.cast(-1, self.real)
        n = ti.Vector([0, 0, 1], dt=self.real)
        r2 = radius * radius
        if feature < self.n_faces:
            h = self.face_height(feature, c)
            if h * h < r2:
                if self.face_inside(feature, c):
                    n = self.face_normal[feature] * (1 if h >= 0 else -1)
                    delta = radius - ti.abs(h)
        elif feature < self.n_faces + self.n_edges:
            e = feature - self.n_faces
            s = self.along(e, c)
            if s > 0 and s < self.edge_len2[e]:
                r = c - (self.x[self.edge_a[e]] + (s / self.edge_len2[e]) * self.edge_dir[e])
                if r.norm_sqr() < r2:
                    ok = True
                    for q in range(self.edge_face_start[e], self.edge_face_start[e + 1]):
                        slot = self.edge_face_slot[q]
                        if self.side(slot // 3, slot % 3, c) > 0:
                            ok = False
                    if ok:
                        delta, n = _from_point(r, radius, n)
        else:
            v = feature - self.n_faces - self.n_edges
            r = c - self.x[v]
            if r.norm_sqr() < r2:
                ok = True
                for q in range(self.vertex_edge_start[v], self.vertex_edge_start[v + 1]):
                    e = self.vertex_edge[q]
                    s = self.along(e, c)
                    if self.edge_a[e] == v:
                        if s > 0:
                            ok = False
                    elif s < self.edge_len2[e]:
                        ok = False
                if ok:
                    delta, n = _from_point(r, radius, n)
        return delta, n


@ti.data_oriented
class MeshSet(Turning):
    """Every mesh wall of a simulation and their motion (:class:`~taichi_dem.walls.rotation_fields.Turning`:
    per mesh its centre, axis, speed, and the angle and step count of its last speed change)."""

    def __init__(self, walls, cell: float, real, rows):
        super().__init__(walls, real)
        self.meshes = [MeshGeometry(w, cell, real) for w in self.walls]
        self.rows = tuple(rows)              # each mesh's row of the coefficient table

    def destroy(self):
        for m in self.meshes:
            m.destroy()
        super().destroy()
