"""Triangle meshes for mesh walls: STL/OBJ files in and out, and their checks.

A mesh is ``(vertices, faces)``: ``vertices`` float64 (V, 3) [m], ``faces``
int64 (F, 3) indices into ``vertices``. A face's orientation is its vertex
order (right-hand rule: the normal of ``(a, b, c)`` is ``(b - a) x (c - a)``);
nothing here ever flips it, so a drum whose normals point inward stays so.

Files are read with trimesh (``process=False``: no repair, no reorientation),
then coincident vertices are merged (an STL stores every corner of every
triangle separately; the contact code needs shared vertices and edges) and
zero-area and repeated faces are dropped. The normal stored per facet in an
STL is ignored: the vertex order decides, as the STL format says it should.
"""
import math
import numbers
import os

import numpy as np

from ..io.atomic import atomic_path

SUFFIXES = (".stl", ".obj")
_FILE_TYPES = {".stl": "stl", ".obj": "obj"}


def check_mesh(vertices, faces):
    """Validate a triangle mesh and return it as (float64 (V, 3), int64 (F, 3)).

    TypeError for non-numeric vertices or non-integer faces; ValueError for
    wrong shapes, empty arrays, non-finite coordinates, indices outside
    ``[0, V)``, faces with a repeated index or zero area (relative to their
    longest edge, 1e-12) and faces repeated on the same three vertices.
    """
    v = np.asarray(vertices)
    if v.dtype == object or v.dtype == bool or not (np.issubdtype(v.dtype, np.floating)
                                                     or np.issubdtype(v.dtype, np.integer)):
        raise TypeError(f"vertices must be a (V, 3) array of real numbers [m], got dtype {v.dtype}")
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
        raise ValueError(f"vertices must have shape (V, 3) with V >= 3, got {v.shape}")
    v = np.ascontiguousarray(v, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(v), axis=1))[0])
        raise ValueError(f"vertices must be finite, vertex {bad} is {v[bad].tolist()}")
    f = np.asarray(faces)
    if f.dtype == bool or not np.issubdtype(f.dtype, np.integer):
        raise TypeError(f"faces must be a (F, 3) array of integer vertex indices, got dtype {f.dtype}")
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1:
        raise ValueError(f"faces must have shape (F, 3) with F >= 1, got {f.shape}")
    f = np.ascontiguousarray(f, dtype=np.int64)
    out = (f < 0) | (f >= len(v))
    if out.any():
        bad = int(np.flatnonzero(out.any(axis=1))[0])
        raise ValueError(f"faces must index vertices 0..{len(v) - 1}, face {bad} is {f[bad].tolist()}")
    tri = v[f]
    cross = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    flat = cross <= 1e-12 * longest ** 2
    if flat.any():
        bad = int(np.flatnonzero(flat)[0])
        raise ValueError(f"faces must have non-zero area, face {bad} {f[bad].tolist()} is degenerate "
                         f"({int(flat.sum())} such faces)")
    _, first, counts = np.unique(np.sort(f, axis=1), axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        bad = int(first[np.flatnonzero(counts > 1)[0]])
        raise ValueError(f"faces must not repeat, face {bad} {f[bad].tolist()} occurs more than once")
    return v, f


def _scale(scale) -> float:
    if isinstance(scale, bool) or not isinstance(scale, numbers.Real):
        raise TypeError(f"scale must be a real number, got {type(scale).__name__} {scale!r}")
    scale = float(scale)
    if not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"scale must be a finite number > 0 (e.g. 1e-3 for a file in mm), got {scale!r}")
    return scale


def _suffix(path) -> str:
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"mesh file {os.fspath(path)!r} has suffix {suffix!r}; "
                         f"allowed suffixes: {', '.join(SUFFIXES)}")
    return suffix


def read_mesh(path, scale=1.0):
    """Read an STL (binary or ASCII) or OBJ file: returns (vertices, faces).

    ``scale`` [m per file unit] multiplies the coordinates (1e-3 for a file
    in mm). Returns ``vertices`` float64 (V, 3) [m] and ``faces`` int64 (F, 3),
    with coincident vertices merged (trimesh's default 1e-8 file units),
    unreferenced vertices, zero-area faces and repeated faces dropped, and
    each face's winding as in the file. FileNotFoundError when ``path`` is
    missing, ValueError for another suffix, an unreadable or empty file or
    non-finite coordinates.
    """
    import trimesh

    scale = _scale(scale)
    suffix = _suffix(path)
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"mesh file not found: {path!r}")
    try:
        loaded = trimesh.load_mesh(path, file_type=_FILE_TYPES[suffix], process=False)
    except Exception as exc:  # trimesh raises many kinds on malformed files
        raise ValueError(f"could not read mesh file {path!r}: {exc}") from exc
    if isinstance(loaded, trimesh.Scene):                     # several objects (older trimesh)
        loaded = loaded.to_mesh() if hasattr(loaded, "to_mesh") else loaded.dump(concatenate=True)
    elif isinstance(loaded, (list, tuple)):
        loaded = trimesh.util.concatenate(list(loaded))
    v = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=np.float64)
    f = np.asarray(getattr(loaded, "faces", np.empty((0, 3))), dtype=np.int64)
    if len(f) == 0 or len(v) == 0:
        raise ValueError(f"mesh file {path!r} holds no triangles")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"mesh file {path!r} has non-finite vertex coordinates")
    # A bare mesh (no normals, no UVs): merging looks at positions only.
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False, validate=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise ValueError(f"mesh file {path!r} holds only zero-area triangles")
    return check_mesh(np.asarray(mesh.vertices, dtype=np.float64) * scale,
                      np.asarray(mesh.faces, dtype=np.int64))


def write_stl(path, vertices, faces, ascii=False):
    """Write a mesh to an STL file (binary, or ASCII when ``ascii``), atomically.

    ``vertices`` (V, 3) [m] as written (no unit change), ``faces`` (F, 3);
    winding and face order kept. The file appears complete or not at all.
    """
    import trimesh

    if os.path.splitext(os.fspath(path))[1].lower() != ".stl":
        raise ValueError(f"write_stl path must end in .stl, got {os.fspath(path)!r}")
    v, f = check_mesh(vertices, faces)
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False, validate=False)
    data = mesh.export(file_type="stl_ascii" if ascii else "stl")
    with atomic_path(os.fspath(path)) as tmp:
        with open(tmp, "w" if isinstance(data, str) else "wb") as out:
            out.write(data)
