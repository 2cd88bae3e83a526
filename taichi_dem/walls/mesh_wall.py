"""A triangle-mesh wall, rigid, optionally rotating about an axis: ``MeshWall``.

The mesh is a surface of shared vertices and edges. A grain touches it where
its centre's distance to the surface has a local minimum closer than its
radius; each such minimum lies on one *feature*, a face, an edge or a vertex,
and is one contact (docs/model.md, "Mesh walls"):

* face ``f``: the centre projects strictly inside the triangle (on either
  side); ``n`` is the face normal towards the centre;
* edge ``e``: the centre projects strictly inside the segment, and moving off
  the edge into any of its faces would not bring the surface closer (so a grain
  over the shared edge of two coplanar triangles sees the edge once, not two
  faces); ``n`` points from the closest point to the centre;
* vertex ``v``: moving along none of its edges brings the surface closer.

Every test is a sign of a number that the neighbouring features compute the
same way, so where one feature's region ends the next one's begins: no
contact is counted twice or lost at a shared edge.
"""
import dataclasses

import numpy as np

from ..core.arguments import finite_vector, real, unit_vector
from ..model.material import Material


def cylinder_bounds(center, axis, radius, z_lo, z_hi):
    """(lo, hi) [m] of the box around the cylinder of ``radius`` about the unit ``axis`` through
    ``center``, from ``z_lo`` to ``z_hi`` along it: what a body turning about that axis sweeps."""
    c, a = np.asarray(center, float), np.asarray(axis, float)
    ends = np.stack([c + z_lo * a, c + z_hi * a])
    spread = radius * np.sqrt(np.clip(1.0 - a * a, 0.0, 1.0))
    return ends.min(axis=0) - spread, ends.max(axis=0) + spread


def _merged(vertices, faces):
    """The mesh checked (``mesh_files.check_mesh``), with exactly coincident vertices merged:
    a triangle soup (every face its own corners, as STL stores them) becomes a surface whose
    shared edges are felt once."""
    from .mesh_files import check_mesh
    v, f = check_mesh(vertices, faces)
    unique, inverse = np.unique(v, axis=0, return_inverse=True)
    if len(unique) < len(v):
        v, f = check_mesh(unique, inverse.reshape(-1)[f])
    return v, f


@dataclasses.dataclass(frozen=True, eq=False)
class MeshWall:
    """A rigid triangle mesh, turning at ``angular_velocity`` about ``axis`` through ``center``.

    Attributes:
        vertices: (V, 3) vertex positions [m] at the start.
        faces: (F, 3) vertex indices of each triangle. Both sides of a face push
            grains away; the right-hand normals matter only to the start-up check of
            a closed mesh, which takes them to point into the grains' space (a drum's
            inwards, a lifter's or an obstacle's outwards). Exactly coincident vertices
            are merged; the mesh must be conforming (no T-junctions: an edge ending
            in the middle of another is a boundary, felt as one).
        center: a point of the rotation axis [m].
        axis: direction of the axis (normalised); rotation is right-handed about it.
        angular_velocity: Omega [rad/s] (change it during a run with
            ``Simulation.set_drum_speed``).
        material: a :class:`Material` whose contact coefficients the contacts use
            (its density and radius do not apply); ``None``: the grains'.

    A point ``p`` of the wall moves at ``Omega axis x (p - center)``, and
    ``Omega axis`` enters ``omega_rel``, as for a :class:`Drum`. Grain-mesh
    contacts are kept in a sparse list per grain, rebuilt with the grain lists.
    """

    vertices: np.ndarray
    faces: np.ndarray
    center: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    angular_velocity: float = 0.0
    material: Material | None = None

    def __post_init__(self):
        v, f = _merged(self.vertices, self.faces)
        v.flags.writeable = False
        f.flags.writeable = False
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "center", finite_vector("center", self.center))
        object.__setattr__(self, "axis", unit_vector("axis", self.axis))
        object.__setattr__(self, "angular_velocity", real("angular_velocity", self.angular_velocity))
        if self.material is not None and not isinstance(self.material, Material):
            raise TypeError(f"material must be a taichi_dem.Material or None (the grains' own), "
                            f"got {type(self.material).__name__}")

    @classmethod
    def from_file(cls, path, scale: float = 1.0, **kwargs) -> "MeshWall":
        """The mesh of an STL (binary or ASCII) or OBJ file, its coordinates times ``scale``
        (e.g. 1e-3 for a file in millimetres); ``kwargs``: the other attributes."""
        from .mesh_files import read_mesh
        vertices, faces = read_mesh(path, scale=scale)
        return cls(vertices, faces, **kwargs)

    @property
    def n_surfaces(self) -> int:
        """Dense per-grain history slots: none (mesh contacts live in a sparse list)."""
        return 0

    @property
    def surface_materials(self) -> tuple:
        return (self.material,)

    def bounds(self):
        """(lo, hi) [m]: the box around the mesh as given; for a mesh built turning
        (``angular_velocity`` not 0), around all it sweeps. A mesh set turning later by
        ``Simulation.set_drum_speed`` is boxed as built."""
        if self.angular_velocity == 0.0:
            return self.vertices.min(axis=0), self.vertices.max(axis=0)
        rel = self.vertices - np.asarray(self.center)
        z = rel @ np.asarray(self.axis)
        rho = np.linalg.norm(rel - np.outer(z, self.axis), axis=1)
        return cylinder_bounds(self.center, self.axis, float(rho.max()), float(z.min()), float(z.max()))

    def misplaced(self, position, radius, tolerance):
        """Start-up check: the grains closer to the surface than ``1 - tolerance`` of their
        radius (cutting into it) and, for a closed mesh, those inside its solid (see
        ``mesh_topology.enclosed``), and the words for it."""
        from .mesh_topology import distance_to_mesh, enclosed
        at = np.asarray(self.center)
        gap = distance_to_mesh(position - at, self.vertices - at, self.faces, 2.0 * float(radius.max()))
        cut = gap < (1.0 - tolerance) * radius
        if cut.any():
            return cut, "cutting into"
        return enclosed(position - at, self.vertices - at, self.faces), "inside the solid of"

    def features_within(self, position, reach, cell):
        """Per grain (``position`` (N, 3) [m], the mesh as built), how many of the mesh's
        features are within ``reach`` (N,) [m] (``<= cell``): the length of its mesh list."""
        from .mesh_topology import features_within
        at = np.asarray(self.center)
        return features_within(position - at, np.asarray(reach, dtype=float), self.vertices - at,
                               self.faces, cell)

    def record(self) -> dict:
        """JSON-able fields (vertices and faces as nested lists; floats round-trip exactly)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["vertices"] = self.vertices.tolist()
        out["faces"] = self.faces.tolist()
        out["material"] = None if self.material is None else dataclasses.asdict(self.material)
        return out
