"""Effects: what a scene does not ask for is compiled out and changes nothing."""
import dataclasses

import numpy as np
import pytest

import taichi_dem as td
from helpers import lattice_cluster


def run(mat, fx, steps=200):
    pos, vel, spin = lattice_cluster(3, mat.radius, spacing_factor=2.1, speed=0.3, seed=2)
    sim = td.Simulation(mat, fx, dt=td.dt_fraction(mat, 50))
    sim.add_wall(td.PlaneWall(point=(0, 0, -0.004), normal=(0, 0, 1)))
    sim.add_particles(pos, velocity=vel, angular_velocity=spin)
    sim.step(steps)
    return sim


@pytest.mark.parametrize("on, off, zero", [
    ({"rolling": "sds"}, {"rolling": None}, {"k_r": 0.0, "gamma_r": 0.0, "mu_r": 0.0}),
    ({"twisting": "sds"}, {"twisting": None}, {"k_tw": 0.0, "gamma_tw": 0.0, "mu_tw": 0.0}),
])
def test_an_effect_with_zero_coefficients_equals_the_effect_off(on, off, zero):
    mat = td.Material()
    a = run(dataclasses.replace(mat, **zero), td.Effects(**on)).snapshot()
    b = run(mat, td.Effects(**off)).snapshot()
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=1e-15)
    # and with its coefficients the effect does change the motion
    changed = run(mat, td.Effects(**on)).snapshot()["angular_velocity"]
    assert not np.allclose(changed, b["angular_velocity"], rtol=1e-9, atol=0)


def test_disabled_effects_allocate_no_history():
    sim = run(td.Material(), td.Effects(tangential=False, rolling="viscous"), steps=1)
    assert sim.pool.xi_t is None and sim.pool.theta_r is None and not sim.pool.has_history
    assert sim._wall_set.xi_t is None
    normal_only = run(td.Material(), td.Effects(tangential=False, rolling=None), steps=1)
    assert normal_only.pool.partner_torque is None
    full = run(td.Material(), td.Effects(), steps=1)
    assert full.pool.xi_t is not None and full.pool.theta_r is not None and full.pool.theta_tw is None
    assert full.pool.bytes_per_grain() > sim.pool.bytes_per_grain()
    twisting = run(td.Material(), td.Effects(twisting="sds"), steps=1)
    assert twisting.pool.theta_tw is not None and twisting._wall_set.theta_tw is not None
    assert twisting.pool.bytes_per_grain() > full.pool.bytes_per_grain()


def test_rolling_models_differ():
    mat = td.Material()
    spins = {r: run(mat, td.Effects(rolling=r)).snapshot()["angular_velocity"] for r in ("sds", "viscous", None)}
    assert not np.allclose(spins["sds"], spins[None])
    assert not np.allclose(spins["viscous"], spins[None])


@pytest.mark.parametrize("kwargs, match", [
    ({"rolling": "coulomb"}, "rolling must be one of"),
    ({"rolling": "SDS"}, "rolling must be one of"),
    ({"tangential": "yes"}, "tangential must be True or False"),
    ({"gravity": (0, -9.81)}, "gravity must have 3 components"),
    ({"gravity": (0, 0, float("nan"))}, "gravity must be finite"),
])
def test_unknown_effects_are_refused(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        td.Effects(**kwargs)
