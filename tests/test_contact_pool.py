"""The contact pool: history survives rebuilds and growth, periodic images, no overflow."""
import math

import numpy as np
import pytest

import taichi_dem as td
from helpers import lattice_cluster, touching_pairs


def dense_cluster_run(skin=None, contacts_per_grain=16, steps=300, periodic=None, shift=0.0):
    mat = td.Material()
    pos, vel, spin = lattice_cluster(4, mat.radius, spacing_factor=2.02, speed=0.2, seed=5)
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50), skin=skin,
                        contacts_per_grain=contacts_per_grain, periodic=periodic)
    sim.add_particles(pos + shift, velocity=vel, angular_velocity=spin)
    sim.step(steps)
    return sim


def test_history_is_carried_across_rebuilds():
    """skin = 0 rebuilds the lists every step; the default skin a few times. Each surviving
    contact keeps its tangential and rolling history, so the two runs agree to round-off;
    a run that dropped the history at each rebuild would not."""
    every_step = dense_cluster_run(skin=0.0)
    verlet = dense_cluster_run()
    assert every_step.rebuilds >= 300 > 10 * verlet.rebuilds
    a, b = every_step.snapshot(), verlet.snapshot()
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-9, atol=1e-12 * np.abs(b[key]).max())


def test_pool_grows_instead_of_dropping_contacts():
    small = dense_cluster_run(contacts_per_grain=1)
    large = dense_cluster_run(contacts_per_grain=32)
    assert small.pool.capacity > 1
    a, b = small.snapshot(), large.snapshot()
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(a[key], b[key])


def test_oblique_frictional_collision_across_a_periodic_boundary_matches_the_interior_one():
    mat = td.Material()
    length = 0.012

    def run(offset_x):
        sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50),
                            periodic={"x": (0.0, length), "y": (0.0, length), "z": (0.0, length)})
        centre = np.array([offset_x, 0.006, 0.006])
        pos = centre + [[-0.96e-3, -3e-4, 0], [0.96e-3, 3e-4, 0]]   # 11 um apart, oblique
        sim.add_particles(pos % length, velocity=[[0.1, 0.02, 0], [-0.1, -0.02, 0]],
                          angular_velocity=[[0, 0, 100.0], [0, 0, -50.0]])
        sim.step(150)
        return sim.snapshot()

    inside = run(0.006)
    across = run(0.0)          # the contact point sits on the x boundary
    np.testing.assert_allclose(across["velocity"], inside["velocity"], rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(across["angular_velocity"], inside["angular_velocity"], rtol=1e-9, atol=1e-9)
    assert np.abs(inside["velocity"][0, 1] - 0.02) > 1e-3     # friction did act


def test_periodic_axis_too_short_for_the_grid_is_refused():
    sim = td.Simulation(td.Material(), td.Effects(gravity=None), periodic={"x": (0.0, 0.004)})
    sim.add_particles([[0.001, 0, 0]])
    with pytest.raises(ValueError, match="periodic length along x"):
        sim.step(1)


def test_parallel_runs_are_reproducible_bit_for_bit():
    """A cluster above the serial threshold, so the loops run on every CPU thread: loads
    are gathered per grain in partner order without float atomics, so two runs agree exactly."""
    from taichi_dem.core.backend import serial_below
    side = int(math.ceil(max(serial_below() + 1, 1000) ** (1 / 3)))   # off the CPU serial_below() is 0

    def run():
        mat = td.Material()
        pos, vel, spin = lattice_cluster(side, mat.radius, spacing_factor=2.05, speed=0.3, seed=11)
        assert len(pos) > serial_below()
        sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 30))
        sim.add_particles(pos, velocity=vel, angular_velocity=spin)
        sim.step(400)
        assert sim.touching_pairs() > 50
        return sim.snapshot()

    a, b = run(), run()
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(a[key], b[key])


def test_incoming_lists_are_the_inverse_of_the_partner_lists():
    """After rebuilds, every slot (i, k < count[i]) names a partner j > i (ascending),
    and j's incoming list holds exactly the slots naming j, once each, ascending.
    The lattice gives most grains three partners: on Vulkan (Mesa lavapipe) a loop over a
    grain's partners with an integer atomic inside stopped after two, which dropped the third
    pair's load on its partner (tests/test_gpu_path.py: grains blew apart); this names it."""
    sim = dense_cluster_run(steps=200)
    assert sim.rebuilds > 1
    pool, n = sim.pool, sim.n_particles
    count, partner = pool.count.to_numpy(), pool.partner.to_numpy()
    in_count, incoming, start = pool.in_count.to_numpy(), pool.incoming.to_numpy(), pool.start.to_numpy()
    snap = sim.snapshot()
    naming = [[] for _ in range(n)]
    for i in range(n):
        row = partner[i, :count[i]]
        assert np.all(row > i) and np.all(np.diff(row) > 0), (i, row)
        for k, j in enumerate(row):
            naming[j].append(start[i] + k)
    assert np.bincount(count, minlength=4)[3] > 10          # many grains with three partners
    for j in range(n):
        assert incoming[j, :in_count[j]].tolist() == naming[j], (j, incoming[j, :in_count[j]], naming[j])
    assert sim.touching_pairs() == touching_pairs(snap["position"], snap["radius"])


def test_the_pool_starts_with_rows_for_a_dense_packing_and_eight_pairs_a_grain():
    """Without ``contacts_per_grain`` the pool starts with rows of 16 partners (in cell order a
    grain of a settled bed of equal grains lists up to 12, and a pool that grows mid-run compiles
    the step kernel again) and 8 pairs a grain; ``contacts_per_grain=K`` gives rows of K and K N."""
    mat = td.Material()
    pos, _, _ = lattice_cluster(3, mat.radius, spacing_factor=2.5, speed=0.0, seed=1)
    for k, rows, slots in ((None, 16, 8 * len(pos)), (3, 3, 3 * len(pos))):
        sim = td.Simulation(mat, td.Effects(gravity=None), contacts_per_grain=k)
        sim.add_particles(pos)
        sim.build()
        assert (sim.pool.capacity, sim.pool.slots) == (rows, slots)
        sim.destroy()


def test_parallel_loops_give_the_serial_result_bit_for_bit(monkeypatch):
    """Small scenes step on one CPU worker (backend.WORKERS_FROM); larger ones split the
    grains between workers that meet at a barrier (taichi_dem.core.workers), and the rebuild runs
    parallel loops. The same scene with the serial threshold at 0 must give the one-worker
    trajectory to the bit (each grain's arithmetic is the same; the rebuild's atomics only
    fill lists that are sorted afterwards; loads are gathered in partner order), so a race
    between the workers, or a barrier that lets one run ahead, shows here."""
    from taichi_dem.engine import build
    from taichi_dem.core import backend

    def run(effects):
        mat = td.Material()
        pos, vel, spin = lattice_cluster(7, mat.radius, spacing_factor=2.02, speed=0.3, seed=7)
        sim = td.Simulation(mat, effects, dt=td.dt_fraction(mat, 50), contacts_per_grain=2)
        sim.add_particles(pos, velocity=vel, angular_velocity=spin)
        sim.step(300)
        return sim, sim.snapshot()

    effects = td.Effects(tangential=True, rolling="sds", gravity=None)
    monkeypatch.setattr(backend, "WORKERS_FROM", 10**9)
    serial, a = run(effects)
    monkeypatch.setattr(build, "serial_below", lambda: 0)
    monkeypatch.setattr(backend, "WORKERS_FROM", 0)
    parallel, b = run(effects)
    assert not parallel._serial and parallel.pool.capacity > 2 and parallel.rebuilds > 2
    assert serial._team.workers == 1
    assert parallel._team.workers == (backend.cpu_threads() if backend.on_cpu() else 1)
    assert serial.rebuilds == parallel.rebuilds and serial.touching_pairs() == parallel.touching_pairs() > 50
    for key in ("position", "velocity", "angular_velocity", "force", "torque"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
