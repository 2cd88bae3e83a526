"""The Hertz normal law (docs/model.md, "Hertz normal force") and the law registry.

Closed forms are written out here, not taken from the library: for two equal grains of
radius R, mass m = 4/3 pi rho R^3: m* = m / 2, R* = R / 2, E* = E / (2 (1 - nu^2)); for a
grain on a wall, m* = m, R* = R and 1/E* = (1 - nu_g^2)/E_g + (1 - nu_w^2)/E_w. The
undamped contact time at impact speed v is t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5) (the
literature's rounding of 2.8683).
"""
import dataclasses
import math

import numpy as np
import pytest
import taichi as ti

import taichi_dem as td
from helpers import lattice_cluster
from taichi_dem.analysis.collision import head_on
from taichi_dem.laws import registry
from taichi_dem.laws.hertz import hertz_normal_force

HERTZ = td.Effects(normal="hertz", gravity=None)


def mass(mat):
    return 4.0 / 3.0 * math.pi * mat.density * mat.radius**3


def literature_contact_time(m_star, r_star, e_star, v):
    """t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5), as the issue (and the literature) writes it."""
    return 2.87 * (m_star**2 / (r_star * e_star**2 * v)) ** 0.2


def pair_constants(mat):
    return mass(mat) / 2, mat.radius / 2, mat.youngs_modulus / (2 * (1 - mat.poisson_ratio**2))


@ti.kernel
def _hertz(delta: ti.f64, v_n: ti.f64, r_star: ti.f64, e_star: ti.f64, gamma: ti.f64,
           clamp: ti.template()) -> ti.f64:
    return hertz_normal_force(delta, v_n, r_star, e_star, gamma, clamp)


def test_hertz_force_is_four_thirds_e_star_a_delta_plus_a_dashpot_on_a():
    # R* delta = 8e-4 * 2e-6 = 1.6e-9, so a = 4e-5 m; 4/3 E* a delta = 4/3 * 6e7 * 4e-5 * 2e-6
    assert _hertz(2e-6, 0.0, 8e-4, 6e7, 0.0, False) == pytest.approx(6.4e-3, rel=1e-14)
    # approaching at 0.1 m/s with gamma_hz = 50 Pa s: + 50 * 4e-5 * 0.1 = 2e-4 N
    assert _hertz(2e-6, -0.1, 8e-4, 6e7, 50.0, False) == pytest.approx(6.6e-3, rel=1e-14)
    # separating fast: 6.4e-3 - 500 * 4e-5 * 1 = -1.36e-2 literal, 0 clamped
    assert _hertz(2e-6, 1.0, 8e-4, 6e7, 500.0, False) == pytest.approx(-1.36e-2, rel=1e-13)
    assert _hertz(2e-6, 1.0, 8e-4, 6e7, 500.0, True) == 0.0
    # delta^(3/2): four times the overlap, eight times the elastic force
    assert _hertz(8e-6, 0.0, 8e-4, 6e7, 0.0, False) == pytest.approx(8 * 6.4e-3, rel=1e-14)


def test_effective_modulus_of_a_pair_and_of_a_grain_on_another_material():
    from taichi_dem.laws.hertz import effective_modulus
    glass = td.Material(youngs_modulus=1e8, poisson_ratio=0.3)
    steel = td.Material(youngs_modulus=2e8, poisson_ratio=0.2)
    assert effective_modulus(glass, glass) == pytest.approx(1e8 / (2 * 0.91), rel=1e-14)
    assert effective_modulus(glass, steel) == pytest.approx(1 / (0.91 / 1e8 + 0.96 / 2e8), rel=1e-14)


def test_library_contact_time_is_the_closed_form():
    mat = td.Material()
    m_star, r_star, e_star = pair_constants(mat)
    for v in (0.05, 0.2, 1.0):
        t_c = td.contact_time(mat, effects=HERTZ, speed=v)
        assert t_c == pytest.approx(literature_contact_time(m_star, r_star, e_star, v), rel=1e-3)
        assert td.restitution(mat, effects=HERTZ, speed=v) == 1.0
    # the default speed is material.impact_speed
    assert td.contact_time(mat, effects=HERTZ) == td.contact_time(mat, effects=HERTZ, speed=mat.impact_speed)


@pytest.mark.parametrize("speed", [0.05, 0.2, 1.0])
def test_head_on_hertz_collision_lasts_the_closed_form_time_and_is_elastic(speed):
    """t_c ~ v^(-1/5) E*^(-2/5): over 0.05-1 m/s it changes by 20^(1/5) = 1.82, so a wrong
    exponent fails the 1 % tolerance, and E scaled by 1.3 moves t_c by -10 %. Symplectic Euler
    at t_c / 200 has an error of order 1e-4 here."""
    mat = td.Material()
    m_star, r_star, e_star = pair_constants(mat)
    expected = literature_contact_time(m_star, r_star, e_star, speed)
    res = head_on(mat, HERTZ, speed=speed, dt=expected / 200)
    assert res.contact_time == pytest.approx(expected, rel=1e-2)
    assert res.contact_time == pytest.approx(td.contact_time(mat, effects=HERTZ, speed=speed), rel=2e-3)
    assert res.restitution == pytest.approx(1.0, abs=1e-5)
    # the deepest overlap of the undamped impact: (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)
    d_max = (15 * m_star * speed**2 / (16 * e_star * math.sqrt(r_star))) ** 0.4
    assert res.max_overlap == pytest.approx(d_max, rel=2e-3)


def test_scaled_modulus_fails_the_contact_time_check():
    """The check above would catch a law 30 % off: E * 1.3 gives t_c 10 % shorter."""
    mat = td.Material()
    m_star, r_star, e_star = pair_constants(mat)
    expected = literature_contact_time(m_star, r_star, e_star, 0.2)
    stiffer = dataclasses.replace(mat, youngs_modulus=1.3 * mat.youngs_modulus)
    res = head_on(stiffer, HERTZ, speed=0.2, dt=expected / 200)
    assert abs(res.contact_time / expected - 1) > 0.05


def _wall_contact(mat, speed, wall_material=None):
    """A grain falling on the plane z = 0 at ``speed``: contact time (zero crossings of the
    overlap, interpolated between steps) and restitution."""
    m_star, r_star = mass(mat), mat.radius
    wall = mat if wall_material is None else wall_material
    e_star = 1 / ((1 - mat.poisson_ratio**2) / mat.youngs_modulus
                  + (1 - wall.poisson_ratio**2) / wall.youngs_modulus)
    expected = literature_contact_time(m_star, r_star, e_star, speed)
    dt = expected / 200
    sim = td.Simulation(mat, HERTZ, dt=dt)
    sim.add_wall(td.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material=wall_material))
    sim.add_particles([[0.0, 0.0, mat.radius + 2.5 * speed * dt]], velocity=[[0.0, 0.0, -speed]])
    t, d = [], []
    while not (len(d) > 2 and d[-2] > 0 >= d[-1]):
        assert sim.steps < 2000
        t.append(sim.time)
        d.append(mat.radius - sim.snapshot()["position"][0, 2])
        sim.step(1)
    k0 = next(k for k, x in enumerate(d) if x > 0)
    start = t[k0 - 1] + (t[k0] - t[k0 - 1]) * d[k0 - 1] / (d[k0 - 1] - d[k0])
    end = t[-2] + (t[-1] - t[-2]) * d[-2] / (d[-2] - d[-1])
    v_after = sim.snapshot()["velocity"][0, 2]
    return end - start, v_after / speed, expected


@pytest.mark.parametrize("wall_material", [None, td.Material(youngs_modulus=4e8, poisson_ratio=0.2)])
def test_grain_on_wall_has_m_star_m_r_star_r_and_the_mixed_modulus(wall_material):
    mat = td.Material()
    t_c, e, expected = _wall_contact(mat, 0.3, wall_material)
    assert t_c == pytest.approx(expected, rel=1e-2)
    assert e == pytest.approx(1.0, abs=1e-5)
    assert t_c == pytest.approx(td.model.timestep.wall_contact_time(mat, wall_material, effects=HERTZ, speed=0.3),
                                rel=2e-3)


def test_damped_hertz_restitution_falls_as_the_fifth_root_of_speed():
    """With the dashpot gamma_hz a v_n the dissipated fraction of the energy scales as
    gamma_hz a_max v^2 t_c / (m* v^2) ~ v^(2/5) v^(-1/5) = v^(1/5): for weak damping
    (1 - e) ~ v^(1/5), and not the speed-independent e of a dashpot ~ delta^(1/4)."""
    mat = td.Material(gamma_hz=30.0)
    one_minus_e = []
    for v in (0.05, 0.8):
        dt = td.contact_time(mat, effects=HERTZ, speed=v) / 200
        one_minus_e.append(1 - head_on(mat, dataclasses.replace(HERTZ, limit_damping=False),
                                       speed=v, dt=dt).restitution)
    assert 0.005 < one_minus_e[0] < 0.1
    # measured 1.733 against 16^(1/5) = 1.741; a dashpot ~ delta^(1/4) gives 1, one without a: 0.57
    assert one_minus_e[1] / one_minus_e[0] == pytest.approx(16 ** 0.2, rel=2e-2)
    with pytest.raises(ValueError, match="no closed-form restitution"):
        td.restitution(mat, effects=HERTZ)


def _normal_bound(mat):
    """2 / w of the Hertz normal mode of a pair, at the deepest overlap of an impact at
    impact_speed: w^2 = 2 E* sqrt(R* delta_max) / m*."""
    m_star, r_star, e_star = pair_constants(mat)
    d_max = (15 * m_star * mat.impact_speed**2 / (16 * e_star * math.sqrt(r_star))) ** 0.4
    return 2 / math.sqrt(2 * e_star * math.sqrt(r_star * d_max) / m_star)


def test_dt_past_the_hertz_bound_is_refused():
    mat = td.Material()
    fx = td.Effects(normal="hertz", tangential=False, rolling=None, gravity=None)
    bound = td.critical_dt(mat, fx)
    assert bound == pytest.approx(_normal_bound(mat), rel=1e-12)
    with pytest.raises(ValueError, match=r"past the stability bound .* normal mode, hertz normal law"):
        td.Simulation(mat, fx, dt=1.01 * bound)
    td.Simulation(mat, fx, dt=0.99 * bound)
    # faster impacts reach deeper, stiffer overlaps: the bound shrinks as v^(-1/5)
    fast = dataclasses.replace(mat, impact_speed=32.0)
    assert td.critical_dt(fast, fx) == pytest.approx(bound / 2, rel=1e-12)
    with pytest.raises(ValueError, match="normal mode"):
        td.Simulation(fast, fx, dt=0.99 * bound)
    # the linear law's bound is unchanged by the Hertz coefficients
    linear = td.Effects(tangential=False, rolling=None, gravity=None)
    assert td.critical_dt(fast, linear) == td.critical_dt(mat, linear)


def test_default_dt_of_a_hertz_simulation_is_its_contact_time_over_50():
    mat = td.Material()
    sim = td.Simulation(mat, HERTZ)
    assert sim.dt == pytest.approx(td.contact_time(mat, effects=HERTZ) / 50, rel=1e-15)


def test_unknown_normal_law_and_bad_hertz_coefficients_are_refused():
    with pytest.raises(ValueError, match=r"normal must be one of \('linear', 'hertz'\), got 'bogus'"):
        td.Effects(normal="bogus")
    with pytest.raises(ValueError, match="normal must be one of"):
        td.Effects(normal=None)
    with pytest.raises(ValueError, match="youngs_modulus must be > 0"):
        td.Material(youngs_modulus=0.0)
    with pytest.raises(ValueError, match="poisson_ratio must be <= 0.5"):
        td.Material(poisson_ratio=0.6)
    with pytest.raises(ValueError, match="gamma_hz must be >= 0"):
        td.Material(gamma_hz=-1.0)
    with pytest.raises(ValueError, match="impact_speed must be > 0"):
        td.Material(impact_speed=0.0)


def test_a_law_that_is_not_chosen_has_no_coefficient_on_the_device():
    """The coefficient struct holds only the chosen laws' members (each off law none)."""
    def members(fx):
        sim = td.Simulation(td.Material(), fx)
        sim.add_particles([[0.0, 0.0, 0.0]])
        sim.step(1)
        return set(sim.coef.keys)
    linear, hertz = members(td.Effects(gravity=None)), members(HERTZ)
    assert {"k_n", "gamma_n"} <= linear and not {"e_star", "gamma_hz"} & linear
    assert {"e_star", "gamma_hz"} <= hertz and not {"k_n", "gamma_n"} & hertz
    assert "eta_r" not in linear and "k_tw" not in linear


def test_registry_derives_the_names_and_refuses_clashes():
    names = [c.name for c in registry.coefficients()]
    assert names == [f.name for f in dataclasses.fields(td.Material)][2:]
    assert registry.choices("normal") == ("linear", "hertz")
    assert td.ROLLING_MODELS == ("sds", "viscous", None)
    assert [h.name for h in registry.histories()] == ["xi_t", "theta_r", "theta_tw"]
    with pytest.raises(ValueError, match="already registered"):
        registry.register(registry.SubModel(slot="normal", name="hertz", response=lambda: None))
    with pytest.raises(ValueError, match="slot must be one of"):
        registry.register(registry.SubModel(slot="cohesion", name="jkr", response=lambda: None))
    with pytest.raises(ValueError, match="declared differently"):
        registry.register(registry.SubModel(
            slot="normal", name="other", response=lambda: None,
            coefficients=(registry.Coefficient("k_n", "N m^-1", 1.0, "clash"),)))
    assert registry.choices("normal") == ("linear", "hertz")


def test_hertz_run_with_a_wall_material_resumes_bit_for_bit(tmp_path):
    """Effects(normal="hertz") and the Hertz coefficients survive a checkpoint, and the wall's
    mixed E* is rebuilt from both materials on load."""
    mat = td.Material(gamma_hz=30.0, youngs_modulus=5e7)
    fx = td.Effects(normal="hertz")
    a = td.Simulation(mat, fx)
    a.add_wall(td.PlaneWall(point=(0, 0, -0.00305), normal=(0, 0, 1),
                            material=td.Material(youngs_modulus=4e8, poisson_ratio=0.2)))
    pos, vel, spin = lattice_cluster(3, mat.radius, spacing_factor=2.1, speed=0.3, seed=2)
    a.add_particles(pos, velocity=vel, angular_velocity=spin)
    a.step(300)
    a.save(str(tmp_path / "h.npz"))
    a.step(300)
    b = td.Simulation.load(str(tmp_path / "h.npz"))
    assert b.effects.normal == "hertz" and b.material == mat
    b.step(300)
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(a.snapshot()[key], b.snapshot()[key])
    assert a.touching_pairs() > 0
