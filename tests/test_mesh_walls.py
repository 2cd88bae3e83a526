"""Mesh walls against the analytic walls and closed forms: one contact per local minimum
of the distance to the surface, whatever the triangles."""
import dataclasses
import math
import os

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.walls.mesh_shapes import cylinder

G = 9.81
L = 0.01        # half side of the test squares [m]


def square(half=L, n=1):
    """The square [-half, half]^2 at z = 0 as 2 n^2 triangles (diagonals from (-,-) to (+,+))."""
    s = np.linspace(-half, half, n + 1)
    xx, yy = np.meshgrid(s, s, indexing="ij")
    vertices = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return vertices, faces


def one_grain(wall, position, velocity=(0, 0, 0), spin=(0, 0, 0), fx=None, mat=None, **kw):
    mat = mat or td.Material()
    sim = td.Simulation(mat, fx or td.Effects(), dt=td.dt_fraction(mat, 50), **kw)
    sim.add_wall(wall)
    sim.add_particles([position], velocity=[velocity], angular_velocity=[spin])
    return sim


def trajectory(sim, samples, every):
    out = []
    for _ in range(samples):
        sim.step(every)
        s = sim.snapshot()
        out.append(np.concatenate([s["position"][0], s["velocity"][0], s["angular_velocity"][0]]))
    return np.array(out)


def test_oblique_bounce_on_mesh_square_equals_plane():
    """A spinning grain hitting a flat mesh at an angle (normal, tangential and rolling laws all
    at work) follows the grain on the PlaneWall to round-off, with triangles of 2 cm
    (n = 1) or 2.5 mm (n = 8, so it crosses edges and vertices during the contact)."""
    start = dict(position=(0.0013, -0.0007, 0.00105), velocity=(0.3, 0.2, -0.4), spin=(40.0, -30.0, 20.0))
    plane = trajectory(one_grain(td.PlaneWall(), **start), 40, 20)
    scale = np.abs(plane).max(axis=0)
    for n in (1, 8):
        mesh = trajectory(one_grain(td.MeshWall(*square(n=n)), **start), 40, 20)
        assert mesh[:, 2].min() < 0.001                  # it did touch, and bounced off
        assert mesh[-1, 5] > 0
        assert np.all(np.abs(mesh - plane) <= 1e-12 * scale + 1e-300)


@pytest.mark.parametrize("spin", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_normal_force_stays_mg_across_shared_edges(spin):
    """A grain resting at the overlap m g / k_n slides (or rolls) across the diagonal edge of a
    two-triangle square: the edge is one contact, so the normal force stays m g (within 1e-9)
    on both faces and on the edge, with no double force and no gap."""
    mat = td.Material()
    m = mat.mass()
    delta = m * G / mat.k_n
    v = np.array([-0.2, 0.2, 0.0])
    w = np.cross([0, 0, 1], v) / mat.radius if spin else np.zeros(3)   # rolling without slip
    sim = one_grain(td.MeshWall(*square()), (0.00005, -0.00005, mat.radius - delta), v, w,
                    fx=td.Effects(gravity=(0, 0, -G)))
    sides = []
    for _ in range(400):
        sim.step(1)
        s = sim.snapshot()
        assert s["force"][0, 2] == pytest.approx(m * G, rel=1e-9)
        sides.append(np.sign(s["position"][0, 1] - s["position"][0, 0]))
    assert sides[0] < 0 < sides[-1]                      # it crossed the edge


@pytest.mark.parametrize("rolls", [False, True], ids=["sliding", "rolling"])
def test_springs_cross_the_shared_edge_in_the_same_step(rolls):
    """A grain resting at the overlap m g / k_n slides with spin (or rolls, spinning about
    the normal too) across the diagonal edge of a two-triangle square: the face it leaves
    hands its xi_t, theta_r and theta_tw to the face it enters at the step it crosses, so
    it follows the grain on the PlaneWall to round-off (here, to the bit; the bound is
    1e-12 of each quantity's largest value, 1e-15 m in position). Handed over one step late,
    the new face loads one step without the springs: the grain drifted 1.4e-9 m (sliding)
    and 2.4e-8 m (rolling) from the plane's path by 2000 steps."""
    mat = td.Material()
    delta = mat.mass() * G / mat.k_n
    v = np.array([-0.2, 0.2, 0.0])
    roll = np.cross([0, 0, 1], v) / mat.radius
    spin = roll + [0, 0, 40.0] if rolls else np.array([30.0, 50.0, 40.0])
    fx = td.Effects(gravity=(0, 0, -G), twisting="sds")
    start = dict(position=(0.00005, -0.00005, mat.radius - delta), velocity=tuple(v), spin=tuple(spin), fx=fx)
    plane = trajectory(one_grain(td.PlaneWall(), **start), 50, 40)
    sim = one_grain(td.MeshWall(*square()), **start)
    mesh = trajectory(sim, 50, 40)
    assert mesh[0, 1] < mesh[0, 0] and mesh[-1, 1] > mesh[-1, 0]      # it crossed the diagonal
    held = sim.contacts.mesh_lists.items[0]
    for name in ("xi_t", "theta_r", "theta_tw"):                       # every spring loaded
        assert np.abs(getattr(held, name).to_numpy()).max() > 0
    # per quantity (position, velocity, spin), its largest difference and its largest value
    drift = np.abs(mesh - plane).reshape(-1, 3, 3).max(axis=(0, 2))
    scale = np.abs(plane).reshape(-1, 3, 3).max(axis=(0, 2))
    assert np.all(drift <= 1e-12 * scale), drift


def test_concave_corner_pushes_once_from_each_face():
    """A grain pressed into the corner of an L (floor z = 0 and wall x = 0, two triangles each)
    feels each face once: the force is (k_n d_x, 0, k_n d_z), no push from the corner edge."""
    verts = np.array([[0, -L, 0], [L, -L, 0], [L, L, 0], [0, L, 0], [0, -L, L], [0, L, L]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 5], [0, 5, 4]])
    mat = td.Material()
    d_x, d_z = 2e-6, 5e-6
    fx = td.Effects(tangential=False, rolling=None, gravity=None)
    sim = one_grain(td.MeshWall(verts, faces), (mat.radius - d_x, 0.0003, mat.radius - d_z), fx=fx, mat=mat)
    sim.step(1)
    force = sim.snapshot()["force"][0]
    np.testing.assert_allclose(force, [mat.k_n * d_x, 0.0, mat.k_n * d_z], rtol=1e-9, atol=1e-15)


def _apex():
    """A steep pyramid whose apex (0, 0, 0) points up +z, its sides 80 degrees from level."""
    base = 0.01 * np.array([[math.cos(a), math.sin(a), -math.tan(math.radians(80))]
                            for a in np.linspace(0, 2 * math.pi, 5)[:-1]])
    verts = np.vstack([[0, 0, 0], base])
    faces = np.array([[0, 1 + k, 1 + (k + 1) % 4] for k in range(4)])
    return verts, faces


def test_oblique_impact_at_a_vertex_keeps_angular_momentum_and_energy():
    """Frictionless and undamped, a grain striking a sharp vertex off-centre feels a central
    force from the vertex: symplectic Euler keeps its angular momentum about the vertex
    exactly (each kick is along r - vertex), and it leaves at its incoming speed; it is
    deflected, so the contact was not a plane's."""
    mat = td.Material(gamma_n=0.0)
    fx = td.Effects(tangential=False, rolling=None, gravity=None)
    v0 = np.array([0.0, 0.0, -0.5])
    r0 = np.array([0.0004, 0.0, 0.0012])
    sim = one_grain(td.MeshWall(*_apex()), tuple(r0), tuple(v0), fx=fx, mat=mat)
    m = mat.mass()
    l0 = m * np.cross(r0, v0)
    touched = False
    for _ in range(400):
        sim.step(5)
        s = sim.snapshot()
        r, v = s["position"][0], s["velocity"][0]
        touched |= np.linalg.norm(r) < mat.radius
        np.testing.assert_allclose(m * np.cross(r, v), l0, rtol=0, atol=1e-12 * np.abs(l0).max())
    assert touched and np.linalg.norm(r) > mat.radius
    assert np.linalg.norm(v) == pytest.approx(0.5, rel=2e-4)
    assert v[0] > 0.05                                   # deflected away from the axis


def test_head_on_vertex_impact_restitution_is_the_wall_closed_form():
    """Damped, straight down onto the apex: a one-body spring-dashpot (m* = m), so
    e = exp(-pi zeta / sqrt(1 - zeta^2)) with zeta = gamma_n / (2 sqrt(m k_n))."""
    mat = td.Material(gamma_n=0.02)
    fx = td.Effects(tangential=False, rolling=None, gravity=None)
    sim = one_grain(td.MeshWall(*_apex()), (0.0, 0.0, 0.00102), (0.0, 0.0, -0.5), fx=fx, mat=mat)
    sim.step(3000)
    zeta = mat.gamma_n / (2 * math.sqrt(mat.mass() * mat.k_n))
    e = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert sim.snapshot()["velocity"][0, 2] == pytest.approx(0.5 * e, rel=2e-3)


def test_fine_mesh_grows_the_list_and_a_huge_face_skips_the_grid():
    """Triangles 1/10 of a grain (a grain falling onto them from beyond reach lists dozens of
    features: its list grows past its start capacity) and triangles 10^4 grains wide (left
    out of the grid, tested directly) both give the plane's bounce."""
    start = dict(position=(0.0001, 0.0002, 0.00125), velocity=(0.05, 0.0, -0.3))
    plane = trajectory(one_grain(td.PlaneWall(), **start), 40, 20)
    fine = one_grain(td.MeshWall(*square(half=0.002, n=20)), **start)
    fine.build()
    assert fine.contacts.mesh_lists.items[0].capacity == 8      # nothing within R + skin yet
    got = trajectory(fine, 40, 20)
    assert fine.contacts.mesh_lists.items[0].capacity > 8
    assert plane[:, 2].min() < 0.001 and plane[-1, 5] > 0       # it bounced within the run
    huge = one_grain(td.MeshWall(*square(half=10.0)), **start)
    huge.build()
    assert huge._meshes.meshes[0].n_large == 2
    for mesh in (got, trajectory(huge, 40, 20)):
        np.testing.assert_allclose(mesh, plane, rtol=1e-11, atol=1e-14)


def test_the_host_counts_the_features_within_reach_as_a_search_of_every_feature_does():
    """``features_within`` (the host's count that sizes a grain's mesh list, found through
    the triangle grid) against a search of every face, edge and vertex of a capped drum
    mesh, for points inside, outside and near its edges and cap centres."""
    from taichi_dem.walls.mesh_topology import (features_within, point_segment_distance,
                                                point_triangle_distance, topology)
    x, faces = cylinder(0.008, 0.006, segments=24, axis=(0, 1, 0))
    top = topology(x, faces)
    rng = np.random.default_rng(3)
    cell = 0.0022
    points = np.concatenate([rng.uniform(-0.0095, 0.0095, (3000, 3)),
                             x[rng.integers(0, len(x), 300)] + rng.normal(0, 0.0006, (300, 3))])
    reach = rng.uniform(0.0004, 0.0012, len(points))
    every = np.zeros(len(points), dtype=int)
    for tri in x[faces]:
        every += point_triangle_distance(points, *(np.broadcast_to(c, points.shape) for c in tri)) < reach
    for a, b in zip(top["edge_a"], top["edge_b"]):
        every += point_segment_distance(points, np.broadcast_to(x[a], points.shape),
                                        np.broadcast_to(x[b], points.shape)) < reach
    every += (np.linalg.norm(points[:, None, :] - x[None], axis=2) < reach[:, None]).sum(axis=1)
    assert every.max() >= 2 * 24 + 1            # some point sits at a cap's centre: its fan and spokes
    assert (every > 0).sum() > 300
    np.testing.assert_array_equal(features_within(points, reach, x, faces, cell), every)


def test_each_mesh_list_starts_sized_for_the_features_a_grain_lists():
    """The list a simulation starts with holds each grain's features (the device's build finds
    as many as the host's count said), with the growth rule's headroom: a 64-flat drum 4 mm
    long, whose grains lie on its shell and caps, one at a cap's centre."""
    from taichi_dem.scenes import drum
    sim = drum.build(drum.DrumOptions(quiet=True, wall="mesh", drum_radius=0.01, length=0.004,
                                      fill=0.3, segments=64))[0]
    sim.build()
    lst = sim.contacts.mesh_lists.items[0]
    wall = sim.walls[sim._mesh_walls[0]]
    snap = sim.snapshot()
    cell = 2.0 * snap["radius"].max() + sim.skin
    counted = wall.features_within(snap["position"], snap["radius"] + sim.skin, cell)
    listed = sim._order.as_added(lst.count.to_numpy())      # in the order the grains were added
    assert (counted > 0).sum() > 20 and counted.max() >= 2 * 64 + 1    # a cap's centre among them
    np.testing.assert_array_equal(listed, counted)
    assert lst.capacity == max(8, 4 * math.ceil(1.25 * counted.max() / 4))


def fan_disc(radius, m):
    """A disc of ``m`` triangles fanned from its centre (vertex 0) at z = 0."""
    a = 2 * np.pi * np.arange(m) / m
    vertices = np.vstack([[0.0, 0.0, 0.0], np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(m)])])
    k = np.arange(m)
    return vertices, np.column_stack([np.zeros(m, dtype=int), 1 + k, 1 + (k + 1) % m])


def test_a_grain_at_a_fans_centre_lists_each_feature_once_and_compiles_one_step_kernel(monkeypatch):
    """A grain over the centre of a disc fanned into 64 triangles is within reach of its 64
    faces, their 64 spokes and the centre vertex, and of nothing else: 129 features. Its list
    is sized for 129 (x1.25 up to a multiple of 4: 164), not for a count that took each
    feature again from every face that lends it (664), and a team of workers, which builds
    its first lists in its step launch, compiles that kernel for this list alone."""
    from taichi_dem.core import backend
    from taichi_dem.engine import step_kernels
    monkeypatch.setattr(backend, "WORKERS_FROM", 0)         # a team for one grain
    holders = set()
    kernel = step_kernels.advance_workers

    def counting(sim, grid, pool, meshes, *args):
        holders.add(id(meshes))
        return kernel(sim, grid, pool, meshes, *args)
    monkeypatch.setattr(step_kernels, "advance_workers", counting)
    mat = td.Material()
    sim = one_grain(td.MeshWall(*fan_disc(0.01, 64)), (0.0, 0.0, 0.999 * mat.radius), mat=mat)
    sim.step(20)
    lst = sim.contacts.mesh_lists.items[0]
    assert int(lst.count.to_numpy()[0]) == 2 * 64 + 1
    assert lst.capacity == 164
    assert sim._team.workers == 2 and len(holders) == 1


@pytest.mark.slow
def test_rolling_resistance_holds_grain_in_mesh_drum_at_atan_mu_r():
    """Steady rolling in a turning 256-segment mesh drum, as in the analytic drum
    (test_walls.py): friction R F_t balances the rolling torque mu_r N R, so the grain sits
    at tan(theta) = mu_r up the rising side, spinning at omega = Omega R_d / R. The faces
    passing under it tilt its contact by up to 180/256 degrees either way and kick it at
    each corner (2 Omega R_d tan(pi/256) = 2 mm/s), so the normal damping is raised (e = 0.3)
    to keep it from hopping, and the spin, which the kicks raise, is held to 10 %."""
    mat = dataclasses.replace(td.model.timestep.settling_material(td.Material(mu_r=0.3), 0.3),
                              gamma_t=td.Material().gamma_t)
    omega, r_d = math.pi, 0.025
    theta = math.atan(mat.mu_r)
    mesh = td.MeshWall(*cylinder(r_d, 0.01, segments=256, axis=(0, 1, 0)), axis=(0, 1, 0),
                       angular_velocity=omega)
    sim = td.Simulation(mat, td.Effects(rolling="sds"), dt=td.dt_fraction(mat, 50))
    sim.add_wall(mesh)
    rho = r_d - mat.radius + mat.mass() * G * math.cos(theta) / mat.k_n - 2e-6
    sim.add_particles([[-rho * math.sin(theta), 0.0, -rho * math.cos(theta)]],
                      angular_velocity=[[0.0, omega * r_d / mat.radius, 0.0]])
    angles, spins = [], []
    for _ in range(100):
        sim.step(100)
        p = sim.snapshot()
        angles.append(math.atan2(-p["position"][0, 0], -p["position"][0, 2]))
        spins.append(p["angular_velocity"][0, 1])
    # relative to the mesh the grain moves at Omega R_d: one list rebuild per skin / (Omega R_d)
    assert sim.rebuilds < 3 * sim.time * omega * r_d / sim.skin + 2
    assert np.mean(angles[20:]) == pytest.approx(theta, rel=0.02)
    assert np.mean(spins[20:]) == pytest.approx(omega * r_d / mat.radius, rel=0.1)


def mesh_drum_scene(sort_every=0):
    """27 grains settling in a turning 48-segment mesh drum (end caps on)."""
    from helpers import lattice_cluster
    mat = td.model.timestep.settling_material(td.Material())
    sim = td.Simulation(mat, td.Effects(rolling="sds"), dt=td.dt_fraction(mat, 30), sort_every=sort_every)
    wall = sim.add_wall(td.MeshWall(*cylinder(0.008, 0.008, segments=48, axis=(0, 1, 0)), axis=(0, 1, 0),
                                    angular_velocity=0.0))
    pos, vel, spin = lattice_cluster(3, mat.radius, spacing_factor=2.0, speed=0.005, seed=9)
    sim.add_particles(pos + [0, 0, -0.0044], velocity=vel, angular_velocity=spin)
    return sim, wall


def test_mesh_drum_resumes_bit_for_bit_and_ignores_the_grains_order(tmp_path):
    """A checkpoint of a turning mesh drum (its angle, the grain-mesh lists and their
    histories) continues as the uninterrupted run, to the bit; a run whose grains are
    re-sorted in memory every 250 steps follows it to the rounding of the loads' sums in
    another order (a lost history would move a grain by far more), and its re-sorts keep
    the mesh lists it has (no recompilation)."""
    a, wall = mesh_drum_scene()
    a.step(2000)
    a.set_drum_speed(wall, 6.0)
    a.step(600)
    path = str(tmp_path / "mesh.npz")
    a.save(path)
    a.step(900)
    b = td.Simulation.load(path)
    b.step(900)
    c, wall_c = mesh_drum_scene(sort_every=250)
    c.step(2000)
    lists_c = c.contacts.mesh_lists
    c.set_drum_speed(wall_c, 6.0)
    c.step(1500)
    # the re-sorts keep the lists' holder (no list grew): the step kernels take it as a template
    # argument, and a new one made them compile again at every sort
    assert c.contacts.mesh_lists is lists_c
    assert a.drum_angle(wall) == b.drum_angle(wall) == pytest.approx(6.0 * 1500 * a.dt)
    held = a.contacts.mesh_lists.items[0]
    assert held.xi_t.to_numpy().any()                  # the grains lean on the mesh with friction
    for key in ("position", "velocity", "angular_velocity", "angle"):
        np.testing.assert_array_equal(a.snapshot()[key], b.snapshot()[key])
    assert not np.array_equal(c._ids, np.arange(27))
    np.testing.assert_allclose(c.snapshot()["position"], a.snapshot()["position"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(c.snapshot()["angular_velocity"], a.snapshot()["angular_velocity"],
                               rtol=0, atol=1e-8)
    assert np.abs(a.snapshot()["velocity"]).max() > 1e-3   # the drum is turning them


@pytest.mark.parametrize("lifters", [0, 3])
def test_building_a_mesh_drum_writes_no_file(tmp_path, monkeypatch, lifters):
    """The drum scene's generated mesh goes through an STL file, read back as a user's file
    would be; building the scene (not running it) leaves that file nowhere: not in the
    output folder (relative, under the current directory), nor anywhere under it. The wall
    read back is the generated mesh: each vertex within 2e-9 m (an STL keeps float32
    coordinates: half a unit in the last place of 0.015 m is 4.7e-10 m per coordinate), one
    to one, and the same faces with the same winding."""
    from taichi_dem.scenes import drum
    monkeypatch.chdir(tmp_path)
    o = drum.DrumOptions(wall="mesh", segments=16, lifters=lifters, drum_radius=0.015, length=0.008,
                         fill=0.05, out=os.path.join("renders", "drum"))
    sim, _, k, _ = drum.build(o)
    written = [os.path.join(root, name) for root, _, names in os.walk(tmp_path) for name in names]
    assert written == [] and os.listdir(tmp_path) == []
    wall = sim.walls[k]
    vertices, faces = drum.generated_mesh(o)
    assert len(wall.faces) == len(faces) and len(wall.vertices) == len(vertices)
    gap = np.linalg.norm(vertices[:, None, :] - wall.vertices[None, :, :], axis=2)
    match = gap.argmin(axis=1)                        # generated vertex -> the one read back
    assert gap.min(axis=1).max() < 2e-9 and len(set(match)) == len(vertices)

    def rolled(face):                                 # a face from its lowest index: winding kept
        return tuple(np.roll(face, -int(np.argmin(face))))
    assert sorted(rolled(match[f]) for f in faces) == sorted(rolled(f) for f in wall.faces)
