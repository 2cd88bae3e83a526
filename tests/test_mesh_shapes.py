"""Generated drum meshes: closed, consistently wound inward, exact sizes."""
import math

import numpy as np
import pytest

from taichi_dem.walls.mesh_shapes import cylinder, drum_with_lifters, vertex_radius

R, L, N = 0.025, 0.010, 64          # the typical drum: 25 mm radius, 10 mm long
H, W, K = 0.004, 0.002, 6           # 6 lifters 4 mm high, 2 mm wide


def normals(v, f):
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def signed_volume(v, f):
    """Divergence theorem; origin moved to the mean vertex to cut round-off."""
    p = v - v.mean(axis=0)
    return float(np.einsum("ij,ij->i", p[f[:, 0]], np.cross(p[f[:, 1]], p[f[:, 2]])).sum() / 6.0)


def edge_uses(f):
    """Directed edges (a, b) -> count; and undirected edge -> count."""
    directed = np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    _, d_counts = np.unique(directed, axis=0, return_counts=True)
    _, u_counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    return d_counts, u_counts


def assert_closed_oriented(f):
    d_counts, u_counts = edge_uses(f)
    assert np.all(u_counts == 2)              # watertight: every edge on exactly two faces
    assert np.all(d_counts == 1)              # the two faces traverse it oppositely
    return len(u_counts)


def unit(axis):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return a


def test_cylinder_counts_euler_watertight():
    v, f = cylinder(R, L, segments=N)
    assert v.dtype == np.float64 and f.dtype == np.int64
    assert v.shape == (2 * N + 2, 3) and f.shape == (4 * N, 3)
    edges = assert_closed_oriented(f)
    assert len(v) - edges + len(f) == 2


@pytest.mark.parametrize("segments,center,axis", [
    (64, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    (7, (0.3, -0.2, 0.1), (1.0, 2.0, -0.5)),
    (3, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
])
def test_cylinder_normals_point_inward(segments, center, axis):
    v, f = cylinder(R, L, segments=segments, center=center, axis=axis)
    a = unit(axis)
    n = normals(v, f)
    rel = v[f].mean(axis=1) - center
    along = rel @ a
    radial = rel - along[:, None] * a
    cap = np.abs(n @ a) > 0.5
    assert cap.sum() == 2 * segments
    shell_n, shell_r = n[~cap], radial[~cap]
    assert np.allclose(shell_n @ a, 0.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", shell_n, shell_r) < 0.0)
    assert np.allclose(n[cap] @ a, -np.sign(along[cap]), atol=1e-12)   # +axis at the bottom
    assert np.allclose(np.abs(along[cap]), L / 2, rtol=1e-12)


@pytest.mark.parametrize("segments", [3, 4, 7, 64, 200])
def test_cylinder_volume_is_the_prism(segments):
    v, f = cylinder(R, L, segments=segments, center=(0.01, 0.02, -0.03), axis=(0.2, -1.0, 0.4))
    big = vertex_radius(R, segments)
    expected = L * segments / 2 * big ** 2 * math.sin(2 * math.pi / segments)
    assert signed_volume(v, f) == pytest.approx(-expected, rel=1e-12)


def test_vertex_radius_splits_the_error():
    """Vertices e outside the radius, mid-flats e inside: e = r tan^2(pi / 2n)."""
    v, _ = cylinder(R, L, segments=N, center=(1.0, 2.0, 3.0), axis=(0.0, 1.0, 1.0))
    a = unit((0.0, 1.0, 1.0))
    rel = v[:2 * N] - (1.0, 2.0, 3.0)
    dist = np.linalg.norm(rel - (rel @ a)[:, None] * a, axis=1)
    e = R * math.tan(math.pi / (2 * N)) ** 2
    assert np.allclose(dist, R + e, rtol=1e-12)
    mid_flat = vertex_radius(R, N) * math.cos(math.pi / N)
    assert mid_flat == pytest.approx(R - e, rel=1e-12)


def test_open_tube_has_only_the_shell():
    v, f = cylinder(R, L, segments=N, end_caps=False)
    assert v.shape == (2 * N, 3) and f.shape == (2 * N, 3)
    d_counts, u_counts = edge_uses(f)
    assert np.all(d_counts == 1)
    assert (u_counts == 1).sum() == 2 * N         # the two rims
    assert np.all(np.abs(normals(v, f)[:, 2]) < 1e-12)


@pytest.mark.parametrize("kwargs,name,exc", [
    (dict(radius=0.0), "radius", ValueError), (dict(radius=-1.0), "radius", ValueError),
    (dict(radius=math.nan), "radius", ValueError), (dict(length=0.0), "length", ValueError),
    (dict(length=math.inf), "length", ValueError), (dict(segments=2), "segments", ValueError),
    (dict(segments=6.0), "segments", TypeError), (dict(center=(0, 0)), "center", ValueError),
    (dict(center=(0, math.nan, 0)), "center", ValueError), (dict(axis=(0, 0, 0)), "axis", ValueError),
    (dict(end_caps="yes"), "end_caps", TypeError),
])
def test_cylinder_argument_errors(kwargs, name, exc):
    args = dict(radius=R, length=L) | kwargs
    with pytest.raises(exc, match=name):
        cylinder(**args)


def lifter_drum(**kw):
    args = dict(radius=R, length=L, segments=N, lifters=K, lifter_height=H, lifter_width=W) | kw
    return drum_with_lifters(**args)


def test_lifters_counts_and_closed_boxes():
    v, f = lifter_drum()
    assert v.shape == (2 * N + 2 + 8 * K, 3) and f.shape == (4 * N + 12 * K, 3)
    shell_v, shell_f = cylinder(R, L, segments=N)
    assert np.array_equal(v[:len(shell_v)], shell_v) and np.array_equal(f[:len(shell_f)], shell_f)
    assert_closed_oriented(f)
    outer = vertex_radius(R, N) + H / 10
    box = (outer - (R - H)) * W * (L + 2 * H / 10)
    for k in range(K):
        faces = f[4 * N + 12 * k: 4 * N + 12 * (k + 1)]
        assert set(np.unique(faces)) == set(range(2 * N + 2 + 8 * k, 2 * N + 2 + 8 * (k + 1)))
        assert signed_volume(v, faces) == pytest.approx(box, rel=1e-12)   # normals outward


def radial_distance_2d(p):
    """Smallest distance from the axis (the z axis) of the segments of a projected face."""
    q = p[:, :2]
    best = np.inf
    for i in range(3):
        a, b = q[i], q[(i + 1) % 3]
        d = b - a
        t = 0.0 if d @ d == 0 else np.clip(-(a @ d) / (d @ d), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(a + t * d)))
    return best


def test_lifters_innermost_extent_and_spacing():
    v, f = lifter_drum()
    n = normals(v, f)
    side = np.abs(n[:, 2]) < 1e-12                # faces parallel to the axis
    inner = min(radial_distance_2d(v[tri]) for tri in f[side])
    assert inner == pytest.approx(R - H, rel=1e-12)
    ends = f[4 * N:][np.abs(n[4 * N:, 2]) > 0.5]  # bar ends lie outside the caps
    assert np.allclose(np.abs(v[ends][..., 2]), L / 2 + H / 10, rtol=1e-12)
    boxes = v[2 * N + 2:].reshape(K, 8, 3)
    c = boxes.mean(axis=1)
    angles = np.arctan2(c[:, 1], c[:, 0])
    assert np.allclose(np.diff(np.unwrap(angles)), 2 * np.pi / K, rtol=0, atol=1e-12)
    assert angles[0] == pytest.approx(0.0, abs=1e-15)
    for k in range(K):                            # inner faces: normal -u_k, at R - H along u_k
        u = np.array([math.cos(2 * math.pi * k / K), math.sin(2 * math.pi * k / K), 0.0])
        faces = f[4 * N + 12 * k: 4 * N + 12 * (k + 1)]
        fn = normals(v, faces)
        facing = faces[np.isclose(fn @ u, -1.0, rtol=0, atol=1e-12)]
        assert len(facing) == 2
        assert np.allclose(v[facing] @ u, R - H, rtol=1e-12)
        assert np.allclose(np.abs(v[facing] @ np.cross([0, 0, 1.0], u)), W / 2, rtol=1e-12)


def test_lifters_follow_center_and_axis():
    center, axis = np.array([0.1, -0.2, 0.3]), np.array([1.0, 1.0, 1.0]) / math.sqrt(3)
    v0, f0 = lifter_drum()
    v, f = lifter_drum(center=tuple(center), axis=tuple(axis))
    assert np.array_equal(f, f0)
    d0 = np.linalg.norm(v0[:, None] - v0[None], axis=2)     # a rigid motion of the z-axis drum
    d = np.linalg.norm(v[:, None] - v[None], axis=2)
    assert np.allclose(d, d0, rtol=0, atol=1e-15)
    assert np.allclose((v - center) @ axis, v0[:, 2], rtol=0, atol=1e-15)
    assert signed_volume(v, f) == pytest.approx(signed_volume(v0, f0), rel=1e-12)


@pytest.mark.parametrize("kwargs,name,exc", [
    (dict(lifters=0), "lifters", ValueError), (dict(lifters=2.0), "lifters", TypeError),
    (dict(lifter_height=0.0), "lifter_height", ValueError),
    (dict(lifter_height=R), "lifter_height", ValueError),
    (dict(lifter_height=1e-5), "lifter_height", ValueError),      # stays inside the shell
    (dict(lifter_width=-W), "lifter_width", ValueError),
    (dict(lifter_width=0.025), "lifter_width", ValueError),      # neighbours would overlap
    (dict(lifter_width=math.nan), "lifter_width", ValueError),
    (dict(radius=0.0), "radius", ValueError), (dict(segments=2), "segments", ValueError),
])
def test_lifters_argument_errors(kwargs, name, exc):
    with pytest.raises(exc, match=name):
        lifter_drum(**kwargs)


def test_lifter_sizes_are_required():
    with pytest.raises(TypeError, match="lifter_width"):
        drum_with_lifters(R, L, lifter_height=H)
