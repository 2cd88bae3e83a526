"""Small scene builders shared by the tests (numpy-seeded, no Taichi randomness), and the CPUs
the tests that pin threads may use."""
import os

import numpy as np
import pytest


def two_cpus():
    """The CPUs of this process's affinity mask, sorted; skips the test where there are no masks
    or only one CPU."""
    if not hasattr(os, "sched_setaffinity"):
        pytest.skip("no affinity masks on this platform")
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        pytest.skip("one CPU: nothing to pin down to")
    return cpus


def lattice_cluster(n_side, radius, spacing_factor=2.6, speed=0.3, seed=0, box=None):
    """Grains on a jittered cubic lattice with random velocities and spins.

    Returns (position, velocity, angular_velocity) arrays; centred in ``box``
    (lo, hi) when given, else on the origin.
    """
    rng = np.random.default_rng(seed)
    a = spacing_factor * radius
    idx = np.stack(np.meshgrid(*[np.arange(n_side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    jitter = min(0.1, 0.45 * (spacing_factor - 2.0)) * radius      # never overlapping at the start
    pos = (idx - (n_side - 1) / 2) * a + rng.uniform(-1.0, 1.0, idx.shape) * jitter
    if box is not None:
        pos += 0.5 * (box[0] + box[1])
    vel = rng.normal(0, speed, pos.shape)
    vel -= vel.mean(axis=0)
    spin = rng.normal(0, speed / radius, pos.shape)
    return pos, vel, spin


def touching_pairs(position, radius, box_length=None):
    """Number of overlapping pairs (minimum image along every axis when box_length is given)."""
    d = position[:, None, :] - position[None, :, :]
    if box_length is not None:
        d -= box_length * np.round(d / box_length)
    dist = np.linalg.norm(d, axis=-1)
    reach = radius[:, None] + radius[None, :]
    iu = np.triu_indices(len(position), 1)
    return int(np.sum(dist[iu] < reach[iu]))


def kinetic_energy(snap, material):
    m = material.mass(snap["radius"])
    inertia = material.inertia(snap["radius"])
    return 0.5 * np.sum(m * np.sum(snap["velocity"] ** 2, axis=1)) + \
        0.5 * np.sum(inertia * np.sum(snap["angular_velocity"] ** 2, axis=1))


def angular_momentum(snap, material):
    m = material.mass(snap["radius"])[:, None]
    inertia = material.inertia(snap["radius"])[:, None]
    return np.sum(np.cross(snap["position"], m * snap["velocity"]) + inertia * snap["angular_velocity"], axis=0)


def fitted_acceleration(sim, samples, steps_between, grain=0, axis=0):
    """Least-squares slope [m/s^2] of grain ``grain``'s velocity along ``axis``, sampled
    ``samples`` times every ``steps_between`` steps (averages out contact ringing)."""
    t, v = [], []
    for _ in range(samples):
        sim.step(steps_between)
        t.append(sim.time)
        v.append(sim.snapshot()["velocity"][grain, axis])
    return np.polyfit(t, v, 1)[0]


def converging_cluster(contacts_per_grain, sort_every):
    """125 grains of a jittered 5 x 5 x 5 lattice thrown at its centre (no gravity): contacts
    appear all at once, so a pool that starts with one slot per grain must grow mid-run."""
    import taichi_dem as td
    mat = td.Material()
    idx = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pos = (idx - 2.0) * 2.5 * mat.radius
    pos += np.random.default_rng(1).uniform(-0.1, 0.1, pos.shape) * mat.radius
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50),
                        contacts_per_grain=contacts_per_grain, sort_every=sort_every)
    sim.add_particles(pos, velocity=-pos * 40.0)
    return sim

