"""A mesh's features and their neighbours, and the grid of its triangles (host, numpy).

Everything here is computed once, in the mesh's own frame (coordinates
relative to its rotation centre at the start): a rotating mesh is still there,
and the grains are turned into its frame instead.

Features are numbered faces first, then edges, then vertices:
``[0, F)``, ``[F, F + E)``, ``[F + E, F + E + V)``. Edge ``e`` joins vertices
``a < b``; local edge ``k`` of face ``f`` joins its corners ``k`` and ``k + 1``.
"""
import math

import numpy as np

from ..core.cell_hash import hash_cells


def topology(x: np.ndarray, faces: np.ndarray) -> dict:
    """Arrays of the mesh ``x`` (V, 3) [m], ``faces`` (F, 3):

    * ``face_normal`` (F, 3): unit right-hand normal;
    * ``face_edge`` (F, 3): the edge of each local edge;
    * ``face_inward`` (F, 3, 3): per local edge, ``n_f x (x_(k+1) - x_k)``, in the
      face's plane, perpendicular to the edge, pointing into the face [m];
    * ``edge_a``, ``edge_b`` (E,), ``edge_dir`` (E, 3) ``x_b - x_a`` [m], ``edge_len2`` (E,) [m^2];
    * ``edge_face_start`` (E + 1,), ``edge_face_slot``: per edge, the slots ``3 f + k`` of its faces;
    * ``vertex_edge_start`` (V + 1,), ``vertex_edge``: per vertex, its edges.
    """
    f = faces.astype(np.int64)
    corners = x[f]                                               # (F, 3, 3)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    k_next = f[:, [1, 2, 0]]
    lo, hi = np.minimum(f, k_next), np.maximum(f, k_next)
    pairs = np.stack([lo.ravel(), hi.ravel()], axis=1)           # (3F, 2), slot 3 f + k
    edges, face_edge = np.unique(pairs, axis=0, return_inverse=True)
    face_edge = face_edge.reshape(-1, 3)
    inward = np.cross(normal[:, None, :], x[k_next] - corners)   # (F, 3, 3)
    order = np.argsort(face_edge.ravel(), kind="stable")
    edge_face_start = np.searchsorted(face_edge.ravel()[order], np.arange(len(edges) + 1))
    ends = np.concatenate([edges[:, 0], edges[:, 1]])
    edge_ids = np.concatenate([np.arange(len(edges))] * 2)
    by_vertex = np.argsort(ends, kind="stable")
    vertex_edge_start = np.searchsorted(ends[by_vertex], np.arange(len(x) + 1))
    direction = x[edges[:, 1]] - x[edges[:, 0]]
    return {
        "face_normal": normal, "face_edge": face_edge, "face_inward": inward,
        "edge_a": edges[:, 0], "edge_b": edges[:, 1], "edge_dir": direction,
        "edge_len2": np.einsum("ij,ij->i", direction, direction),
        "edge_face_start": edge_face_start, "edge_face_slot": order,
        "vertex_edge_start": vertex_edge_start, "vertex_edge": edge_ids[by_vertex],
    }


def point_segment_distance(p, a, b):
    """Distance [m] from points ``p`` (M, 3) to segments ``(a, b)`` (M, 3 each)."""
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return np.linalg.norm(p - a - t[:, None] * d, axis=1)


def point_triangle_distance(p, a, b, c):
    """Distance [m] from points ``p`` (M, 3) to triangles ``(a, b, c)`` (M, 3 each)."""
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    h = np.einsum("ij,ij->i", p - a, n)
    inside = np.ones(len(p), dtype=bool)
    edge_dist = np.full(len(p), np.inf)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", p - u, np.cross(n, v - u)) >= 0
        edge_dist = np.minimum(edge_dist, point_segment_distance(p, u, v))
    return np.where(inside, np.abs(h), edge_dist)


def _longest(tri: np.ndarray) -> np.ndarray:
    return np.max(np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2), axis=1)


def _bisect(tri: np.ndarray) -> np.ndarray:
    """Each triangle (M, 3, 3) cut in two at the midpoint of its longest edge: (2 M, 3, 3)."""
    k = np.argmax(np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2), axis=1)   # edge k: corner k to k+1
    rows = np.arange(len(tri))
    a, b, c = tri[rows, k], tri[rows, (k + 1) % 3], tri[rows, (k + 2) % 3]
    m = 0.5 * (a + b)
    return np.concatenate([np.stack([a, m, c], 1), np.stack([m, b, c], 1)])


def triangle_cells(x: np.ndarray, faces: np.ndarray, cell: float) -> tuple:
    """Every (face, cell) with the cube of side ``cell`` [m] touching the face.

    The grid is sized from the grains (``cell`` = 2 R_max + skin), not from the
    triangles: a triangle longer than a cell is halved at its longest edge until
    every piece is no longer than a cell (so it lists about its area / cell^2 plus
    its length / cell cells, never its bounding box's volume), and each piece lists
    the cubes of its bounding box (at most 8) whose centre is within the half
    diagonal of the piece: a superset of the cubes the triangle crosses. Returns
    ``(face (M,), cells (M, 3))``, each pair once.
    """
    offsets = np.array([[i, j, k] for i in range(2) for j in range(2) for k in range(2)])
    face_ids, cell_list = [], []
    pieces, owner = x[faces], np.arange(len(faces))
    while len(pieces):
        # pieces no longer than a cell list their cells; the others are halved again
        short = _longest(pieces) <= cell
        done, own = pieces[short], owner[short]
        pieces, owner = _bisect(pieces[~short]), np.tile(owner[~short], 2)
        for part in np.array_split(np.arange(len(done)), max(1, len(done) // (1 << 18))):
            tri, f_part = done[part], own[part]
            lo = np.floor(tri.min(axis=1) / cell).astype(np.int64)
            hi = np.floor(tri.max(axis=1) / cell).astype(np.int64)
            cells = (lo[:, None, :] + offsets[None]).reshape(-1, 3)
            f = np.repeat(f_part, 8)
            tri8 = np.repeat(tri, 8, axis=0)
            keep = np.all(cells <= np.repeat(hi, 8, axis=0), axis=1)
            centre = (cells + 0.5) * cell
            keep &= point_triangle_distance(centre, tri8[:, 0], tri8[:, 1], tri8[:, 2]) <= 0.5 * math.sqrt(3) * cell
            face_ids.append(f[keep])
            cell_list.append(cells[keep])
    pairs = np.unique(np.column_stack([np.concatenate(face_ids), np.concatenate(cell_list)]), axis=0)
    return pairs[:, 0], pairs[:, 1:]


#: A face that would cross more grid cells than this is not put in the grid: every grain
#: tests it at each rebuild instead (a few such faces cost less than their cells' memory).
LARGE_FACE_CELLS = 4096


def large_faces(x: np.ndarray, faces: np.ndarray, cell: float) -> np.ndarray:
    """The faces that would cross more than about ``LARGE_FACE_CELLS`` cells of side ``cell``
    (area / cell^2 + longest edge / cell)."""
    corners = x[faces]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    return area / cell**2 + _longest(corners) / cell > LARGE_FACE_CELLS


def triangle_grid(x: np.ndarray, faces: np.ndarray, cell: float) -> dict:
    """The hashed grid of the triangles: ``bucket_start`` (B + 1,), and per entry, sorted by
    bucket, ``entry_face`` and ``entry_cell`` (to skip other cells of the same bucket);
    ``large``: the faces left out of the grid (:func:`large_faces`), tested by every grain."""
    large = large_faces(x, faces, cell)
    small = np.flatnonzero(~large)
    face, cells = triangle_cells(x, faces[small], cell) if len(small) else (np.zeros(0, np.int64),
                                                                            np.zeros((0, 3), np.int64))
    face = small[face] if len(small) else face
    n_buckets = 1 << max(10, int(math.ceil(math.log2(max(2 * len(face), 2)))))
    bucket = hash_cells(cells, n_buckets)
    order = np.lexsort((face, bucket))
    return {"n_buckets": n_buckets, "cell": cell,
            "bucket_start": np.searchsorted(bucket[order], np.arange(n_buckets + 1)),
            "entry_face": face[order], "entry_cell": cells[order], "large": np.flatnonzero(large)}


def _cell_keys(cells: np.ndarray) -> np.ndarray:
    c = cells.astype(np.int64) + (1 << 20)
    return (c[:, 0] << 42) | (c[:, 1] << 21) | c[:, 2]


def _near_faces(points: np.ndarray, x: np.ndarray, faces: np.ndarray, cell: float):
    """Batches of ``(point, face)`` index pairs: every face that comes within ``cell`` [m] of a
    point (found through the 27 cells of ``triangle_cells`` around it), and some farther; a
    face met in several of those cells comes once in each batch that meets it."""
    large = large_faces(x, faces, cell)
    for f in np.flatnonzero(large):
        yield np.arange(len(points)), np.full(len(points), f)
    small = np.flatnonzero(~large)
    if not len(small):
        return
    face, cells = triangle_cells(x, faces[small], cell)
    face = small[face]
    keys = _cell_keys(cells)
    order = np.argsort(keys, kind="stable")
    keys, face = keys[order], face[order]
    home = np.floor(points / cell).astype(np.int64)
    offsets = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
    for o in offsets:           # one batch per offset, so a large fill's pairs are never all held
        q = _cell_keys(home + o)
        lo, hi = np.searchsorted(keys, q, "left"), np.searchsorted(keys, q, "right")
        counts = hi - lo
        point = np.repeat(np.arange(len(points)), counts)
        entry = np.repeat(lo - np.cumsum(counts) + counts, counts) + np.arange(counts.sum())
        yield point, face[entry]


def distance_to_mesh(points: np.ndarray, x: np.ndarray, faces: np.ndarray, cell: float) -> np.ndarray:
    """Distance [m] from each point (P, 3) to the mesh, exact up to ``cell`` [m] (farther
    points get ``inf``)."""
    best = np.full(len(points), np.inf)
    for point, face in _near_faces(points, x, faces, cell):
        if len(point):
            f = faces[face]
            d = point_triangle_distance(points[point], x[f[:, 0]], x[f[:, 1]], x[f[:, 2]])
            np.minimum.at(best, point, np.where(d <= cell, d, np.inf))
    return best


def features_within(points: np.ndarray, reach: np.ndarray, x: np.ndarray, faces: np.ndarray,
                    cell: float) -> np.ndarray:
    """How many of the mesh's features (faces, edges, vertices) are within ``reach`` [m]
    (P,) of each point (P, 3), for ``reach <= cell`` [m]: what a grain's mesh list holds."""
    top = topology(x, faces)
    n_faces, n_edges = len(faces), len(top["edge_a"])
    n_features = n_faces + n_edges + len(x)
    found = []                                   # point * n_features + feature, repeats allowed
    for point, face in _near_faces(points, x, faces, cell):
        f = faces[face]
        p, r = points[point], reach[point]
        near = point_triangle_distance(p, x[f[:, 0]], x[f[:, 1]], x[f[:, 2]]) < r
        point, face, f, p, r = point[near], face[near], f[near], p[near], r[near]
        # a feature within reach is a face within reach, or an edge or corner of one
        found.append(point * n_features + face)
        for k in range(3):
            e = top["face_edge"][face, k]
            d = point_segment_distance(p, x[top["edge_a"][e]], x[top["edge_b"][e]])
            found.append((point * n_features + n_faces + e)[d < r])
            d = np.linalg.norm(p - x[f[:, k]], axis=1)
            found.append((point * n_features + n_faces + n_edges + f[:, k])[d < r])
    pairs = np.unique(np.concatenate(found)) if found else np.zeros(0, np.int64)
    return np.bincount(pairs // n_features, minlength=len(points))


def enclosed(points: np.ndarray, x: np.ndarray, faces: np.ndarray, chunk: int = 1 << 22) -> np.ndarray:
    """For a closed mesh (every edge on two faces), the points (P, 3) inside its solid, taking
    the right-hand normals to point into the grains' space: where the winding number
    (the faces' solid angles over 4 pi, Van Oosterom and Strackee 1983) is 1 for a mesh of
    positive volume (an obstacle, lifter bars alone), or is 0 inside a mesh of negative volume
    (a drum with inward normals: its grain space has -1, a bar inside it 0, the outside 0).
    An open mesh encloses nothing: all False."""
    top = topology(x, faces)
    if np.any(np.diff(top["edge_face_start"]) != 2):
        return np.zeros(len(points), dtype=bool)
    corners = x[faces]
    volume = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6.0
    winding = np.zeros(len(points))
    step = max(1, chunk // len(faces))
    for s in range(0, len(points), step):
        p = points[s:s + step, None, None, :]
        a, b, c = (corners[None, :, k, :] - p[:, :, 0, :] for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc + np.einsum("pfi,pfi->pf", a, c) * lb \
            + np.einsum("pfi,pfi->pf", b, c) * la
        winding[s:s + step] = 2.0 * np.arctan2(det, den).sum(axis=1) / (4.0 * math.pi)
    return winding > 0.5 if volume > 0 else winding > -0.5
