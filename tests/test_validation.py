"""Bad input is refused with a message naming the parameter and what is allowed."""
import numpy as np
import pytest

import taichi_dem as td


@pytest.mark.parametrize("name", ["density", "radius", "k_n"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_material_refuses_non_positive_required_coefficients(name, value):
    with pytest.raises(ValueError, match=f"{name} must be > 0"):
        td.Material(**{name: value})


@pytest.mark.parametrize("name", ["gamma_n", "k_t", "gamma_t", "mu", "eta_r", "k_r", "gamma_r", "mu_r"])
def test_material_refuses_negative_coefficients_but_allows_zero(name):
    with pytest.raises(ValueError, match=f"{name} must be >= 0"):
        td.Material(**{name: -1e-9})
    assert getattr(td.Material(**{name: 0.0}), name) == 0.0


def test_material_refuses_non_numbers():
    with pytest.raises(TypeError, match="k_n must be a real number"):
        td.Material(k_n="stiff")
    with pytest.raises(ValueError, match="mu must be finite"):
        td.Material(mu=float("inf"))


def test_dt_must_be_positive_and_below_the_stability_bound():
    mat = td.Material()
    with pytest.raises(ValueError, match="dt must be > 0"):
        td.Simulation(mat, dt=0.0)
    with pytest.raises(ValueError, match="dt must be > 0"):
        td.Simulation(mat, dt=-1e-6)
    bound = td.critical_dt(mat, td.Effects())
    with pytest.raises(ValueError, match=r"past the stability bound .* tangential mode"):
        td.Simulation(mat, dt=1.01 * bound)
    td.Simulation(mat, dt=0.99 * bound)


def test_dt_is_checked_against_the_smallest_grain():
    mat = td.Material()
    dt = 0.9 * td.critical_dt(mat, td.Effects())
    sim = td.Simulation(mat, dt=dt)
    sim.add_particles([[0, 0, 0], [0.01, 0, 0]], radius=[1e-3, 0.5e-3])
    with pytest.raises(ValueError, match="radius 0.0005"):
        sim.step(1)


def test_precision_and_periodic_are_checked():
    with pytest.raises(ValueError, match=r"precision must be one of \('f32', 'f64'\)"):
        td.Simulation(precision="f16")
    with pytest.raises(ValueError, match="periodic axis must be one of"):
        td.Simulation(periodic={"w": (0, 1)})
    with pytest.raises(ValueError, match="needs hi > lo"):
        td.Simulation(periodic={"x": (1.0, 0.0)})


@pytest.mark.parametrize("kwargs, error, match", [
    ({"position": np.zeros((3, 2))}, ValueError, r"position must have shape \(N, 3\)"),
    ({"position": [[0, 0, float("nan")]]}, ValueError, "position must be finite; row 0"),
    ({"position": [["a", "b", "c"]]}, TypeError, "position must be an"),
    ({"position": np.zeros((2, 3)), "velocity": np.zeros((3, 3))}, ValueError, r"velocity must have shape \(2, 3\)"),
    ({"position": np.zeros((1, 3)), "velocity": [[0, np.inf, 0]]}, ValueError, "velocity must be finite"),
    ({"position": np.zeros((2, 3)), "radius": -1e-3}, ValueError, "radius must be finite and > 0"),
    ({"position": np.zeros((2, 3)), "radius": [1e-3]}, ValueError, r"radius must be a scalar or have shape \(2,\)"),
])
def test_add_particles_refuses_bad_arrays(kwargs, error, match):
    sim = td.Simulation()
    with pytest.raises(error, match=match):
        sim.add_particles(**kwargs)


def test_walls_and_steps_are_checked():
    sim = td.Simulation()
    with pytest.raises(TypeError, match="wall must be a PlaneWall or Drum"):
        sim.add_wall("floor")
    with pytest.raises(ValueError, match="normal must be a non-zero vector"):
        td.PlaneWall(normal=(0, 0, 0))
    with pytest.raises(ValueError, match="radius must be > 0"):
        td.Drum(radius=-0.01)
    with pytest.raises(ValueError, match="n must be >= 0"):
        sim.step(-1)
    with pytest.raises(TypeError, match="n must be an integer"):
        sim.step(1.5)
    with pytest.raises(ValueError, match="no grains"):
        sim.step(1)
