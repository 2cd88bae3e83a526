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

from ._validate import finite_vector, real, unit_vector
from .material import Material


def _check_arrays(vertices, faces):
    try:
        v = np.array(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError("vertices must be an array of numbers of shape (V, 3) [m]") from None
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise ValueError(f"vertices must have shape (V, 3) with V >= 3, got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("vertices must be finite")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 1:
        raise ValueError(f"faces must have shape (F, 3) with F >= 1, got {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        if not (np.issubdtype(f.dtype, np.floating) and np.all(f == np.round(f))):
            raise TypeError("faces must hold integer vertex indices")
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"faces index vertices 0..{len(v) - 1}, got {f.min()}..{f.max()}")
    area2 = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    scale = np.ptp(v, axis=0).max()
    bad = np.flatnonzero(area2 <= 1e-12 * scale * scale)
    if len(bad):
        raise ValueError(f"faces has {len(bad)} degenerate (zero-area) triangles, e.g. face {bad[0]} "
                         f"= {f[bad[0]].tolist()}")
    return v, f


@dataclasses.dataclass(frozen=True, eq=False)
class MeshWall:
    """A rigid triangle mesh, turning at ``angular_velocity`` about ``axis`` through ``center``.

    Attributes:
        vertices: (V, 3) vertex positions [m] at the start.
        faces: (F, 3) vertex indices of each triangle; a face's normal, for the
            renderer and for nothing else, follows the right-hand rule. Both sides
            of a face push grains away.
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
        v, f = _check_arrays(self.vertices, self.faces)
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

    def misplaced(self, position, radius, tolerance):
        """Start-up check: the grains closer to the surface than ``1 - tolerance`` of their
        radius (cutting into it), and the word for it."""
        from .mesh_topology import distance_to_mesh
        at = np.asarray(self.center)
        gap = distance_to_mesh(position - at, self.vertices - at, self.faces, 2.0 * float(radius.max()))
        return gap < (1.0 - tolerance) * radius, "cutting into"

    def record(self) -> dict:
        """JSON-able fields (vertices and faces as nested lists; floats round-trip exactly)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["vertices"] = self.vertices.tolist()
        out["faces"] = self.faces.tolist()
        out["material"] = None if self.material is None else dataclasses.asdict(self.material)
        return out
