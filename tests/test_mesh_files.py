"""Mesh files: STL (binary, ASCII) and OBJ in, STL out; merging, winding, errors."""
import math
import os

import numpy as np
import pytest

from taichi_dem.walls.mesh_files import check_mesh, read_mesh, write_stl
from taichi_dem.walls.mesh_shapes import cylinder

# A square in z = 0 (normal +z) and a tilted triangle, on float32-exact coordinates.
SQUARE_V = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0], [0.5, 0.25, 3]], float)
SQUARE_F = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 2]])


def normals(v, f):
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def canonical(v, f):
    """Faces as coordinate triples, each rotated (winding kept) to start at its least corner."""
    out = set()
    for tri in v[f]:
        rows = [tuple(p) for p in tri]
        i = rows.index(min(rows))
        out.add(tuple(rows[i:] + rows[:i]))
    return out


def same_geometry(v1, f1, v2, f2):
    assert len(v1) == len(v2) and len(f1) == len(f2)
    assert {tuple(p) for p in v1} == {tuple(p) for p in v2}
    assert canonical(v1, f1) == canonical(v2, f2)


def ascii_stl(triangles, normal=(0.0, 0.0, 0.0)):
    lines = ["solid test"]
    for tri in triangles:
        lines += ["  facet normal %r %r %r" % tuple(normal), "    outer loop"]
        lines += ["      vertex %r %r %r" % tuple(map(float, p)) for p in tri]
        lines += ["    endloop", "  endfacet"]
    return "\n".join(lines + ["endsolid test", ""])


@pytest.mark.parametrize("ascii", [False, True])
def test_stl_round_trip_exact(tmp_path, ascii):
    path = tmp_path / "m.stl"
    write_stl(path, SQUARE_V, SQUARE_F, ascii=ascii)
    with open(path, "rb") as fh:
        assert fh.read(5).startswith(b"solid") == ascii
    v, f = read_mesh(path)
    assert v.dtype == np.float64 and f.dtype == np.int64
    same_geometry(v, f, SQUARE_V, SQUARE_F)       # 9 STL corners merged back to 5 vertices


@pytest.mark.parametrize("ascii", [False, True])
def test_stl_round_trip_drum_keeps_inward_normals(tmp_path, ascii):
    v0, f0 = cylinder(0.025, 0.01, segments=48)
    write_stl(tmp_path / "drum.stl", v0, f0, ascii=ascii)
    v, f = read_mesh(tmp_path / "drum.stl")
    assert v.shape == v0.shape and f.shape == f0.shape          # shared vertices restored
    tol = 0.0 if ascii else 4e-9                                 # binary STL stores float32
    match = np.linalg.norm(v[:, None] - v0[None], axis=2).argmin(axis=1)
    assert np.allclose(v, v0[match], rtol=0, atol=tol)
    assert len(set(match)) == len(v0)
    assert canonical(v0[match], f) == canonical(v0, f0)          # same faces, same winding
    row = {tuple(sorted(t)): i for i, t in enumerate(match[f])}     # read face of each f0 face
    order = [row[tuple(sorted(t))] for t in f0]
    assert np.allclose(normals(v, f)[order], normals(v0, f0), rtol=0, atol=1e-6)


def test_ascii_stl_by_hand_merges_and_ignores_stored_normals(tmp_path):
    square = SQUARE_V[SQUARE_F[:2]]
    flipped = square[:, ::-1]
    (tmp_path / "up.stl").write_text(ascii_stl(square, normal=(0.0, 0.0, -1.0)))   # wrong normal
    (tmp_path / "down.stl").write_text(ascii_stl(flipped, normal=(0.0, 0.0, 1.0)))
    v, f = read_mesh(tmp_path / "up.stl")
    assert v.shape == (4, 3) and f.shape == (2, 3)
    assert np.array_equal(normals(v, f), [[0, 0, 1.0]] * 2)
    v, f = read_mesh(tmp_path / "down.stl")
    assert v.shape == (4, 3)
    assert np.array_equal(normals(v, f), [[0, 0, -1.0]] * 2)


def test_degenerate_and_repeated_faces_dropped(tmp_path):
    tris = list(SQUARE_V[SQUARE_F[:2]])
    tris.append(SQUARE_V[[0, 1, 1]])                      # collapsed corner
    tris.append(SQUARE_V[[0, 1]].tolist() + [[4.0, 0.0, 0.0]])   # collinear: zero area
    tris.append(SQUARE_V[[0, 1, 2]])                      # repeated face
    (tmp_path / "m.stl").write_text(ascii_stl(tris))
    v, f = read_mesh(tmp_path / "m.stl")
    same_geometry(v, f, SQUARE_V[:4], SQUARE_F[:2])       # unused (4, 0, 0) dropped too


OBJ = """# a square as one quad plus a triangle; vertex 6 repeats vertex 2
o part
v 0 0 0
v 2 0 0
v 2 1 0
v 0 1 0
v 0.5 0.25 3
v 2 0 0
vn 0 0 1
f 1//1 2//1 3//1 4//1
f 6 5 3
"""


def test_obj_round_trip(tmp_path):
    (tmp_path / "m.obj").write_text(OBJ)
    v, f = read_mesh(tmp_path / "m.obj")
    same_geometry(v, f, SQUARE_V, np.array([[0, 1, 2], [2, 3, 0], [1, 4, 2]]))
    assert np.allclose(normals(v, f)[:2], [0, 0, 1.0])


def test_obj_to_stl_to_obj_geometry(tmp_path):
    (tmp_path / "M.OBJ").write_text(OBJ)
    v, f = read_mesh(tmp_path / "M.OBJ")
    write_stl(tmp_path / "m.stl", v, f)
    same_geometry(*read_mesh(tmp_path / "m.stl"), v, f)


@pytest.mark.parametrize("scale", [1e-3, 0.5, 25])
def test_scale(tmp_path, scale):
    write_stl(tmp_path / "m.stl", SQUARE_V, SQUARE_F)
    (tmp_path / "m.obj").write_text(OBJ)
    for name in ("m.stl", "m.obj"):
        v, f = read_mesh(tmp_path / name, scale=scale)
        v1, f1 = read_mesh(tmp_path / name)
        assert np.array_equal(v, v1 * scale) and np.array_equal(f, f1)


def test_write_is_atomic_and_replaces(tmp_path):
    path = tmp_path / "m.stl"
    path.write_text("old")
    write_stl(str(path), SQUARE_V, SQUARE_F)
    same_geometry(*read_mesh(path), SQUARE_V, SQUARE_F)
    before = path.read_bytes()
    with pytest.raises(ValueError, match="faces"):
        write_stl(path, SQUARE_V, [[0, 1, 9]])
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["m.stl"]              # no temporary left beside it
    with pytest.raises(ValueError, match=r"\.stl"):
        write_stl(tmp_path / "m.obj", SQUARE_V, SQUARE_F)


def test_read_errors(tmp_path):
    missing = tmp_path / "nope.stl"
    with pytest.raises(FileNotFoundError, match="nope.stl"):
        read_mesh(missing)
    with pytest.raises(ValueError, match=r"\.ply.*\.stl, \.obj"):
        read_mesh(tmp_path / "m.ply")
    (tmp_path / "empty.stl").write_text("solid e\nendsolid e\n")
    with pytest.raises(ValueError, match="no triangles"):
        read_mesh(tmp_path / "empty.stl")
    (tmp_path / "empty.obj").write_text("# nothing\n")
    with pytest.raises(ValueError, match="no triangles"):
        read_mesh(tmp_path / "empty.obj")
    (tmp_path / "flat.stl").write_text(ascii_stl([SQUARE_V[[0, 1, 1]]]))
    with pytest.raises(ValueError, match="zero-area"):
        read_mesh(tmp_path / "flat.stl")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    with pytest.raises(ValueError, match="non-finite"):
        read_mesh(tmp_path / "nan.obj")
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01junk" * 3)
    with pytest.raises(ValueError, match="junk.stl"):
        read_mesh(tmp_path / "junk.stl")


@pytest.mark.parametrize("scale,exc", [(0.0, ValueError), (-1e-3, ValueError), (math.inf, ValueError),
                                       (math.nan, ValueError), ("1", TypeError), (True, TypeError)])
def test_scale_errors(tmp_path, scale, exc):
    write_stl(tmp_path / "m.stl", SQUARE_V, SQUARE_F)
    with pytest.raises(exc, match="scale"):
        read_mesh(tmp_path / "m.stl", scale=scale)


def test_check_mesh_accepts_and_converts():
    v, f = check_mesh(SQUARE_V.astype(np.float32).tolist(), SQUARE_F.astype(np.int32))
    assert v.dtype == np.float64 and f.dtype == np.int64
    assert np.array_equal(v, SQUARE_V) and np.array_equal(f, SQUARE_F)


@pytest.mark.parametrize("vertices,faces,exc,match", [
    (SQUARE_V.astype(str), SQUARE_F, TypeError, "vertices"),
    (SQUARE_V[:, :2], SQUARE_F, ValueError, "vertices"),
    (SQUARE_V[:2], [[0, 1, 1]], ValueError, "vertices"),
    (np.where(SQUARE_V == 3, np.inf, SQUARE_V), SQUARE_F, ValueError, "vertices must be finite"),
    (SQUARE_V, SQUARE_F.astype(float), TypeError, "faces"),
    (SQUARE_V, SQUARE_F[:, :2], ValueError, "faces"),
    (SQUARE_V, np.empty((0, 3), int), ValueError, "faces"),
    (SQUARE_V, [[0, 1, 5]], ValueError, "faces must index"),
    (SQUARE_V, [[0, -1, 2]], ValueError, "faces must index"),
    (SQUARE_V, [[0, 1, 1]], ValueError, "non-zero area"),
    (np.vstack([SQUARE_V, [[4.0, 0, 0]]]), [[0, 1, 5]], ValueError, "non-zero area"),
    (SQUARE_V, [[0, 1, 2], [2, 1, 0]], ValueError, "repeat"),
])
def test_check_mesh_errors(vertices, faces, exc, match):
    with pytest.raises(exc, match=match):
        check_mesh(vertices, faces)
