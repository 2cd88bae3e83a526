"""Rolling in 3-D (bending only, history in the tangent plane), the optional twisting law and
walls with materials of their own, against closed forms (docs/model.md, sections 5-6)."""
import dataclasses
import math

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.analysis.collision import wall_impact


def test_rolling_history_stays_in_the_tangent_plane_of_a_turning_pair():
    """Two touching grains orbit each other (the pair turns about z) while they roll on each
    other about y. theta_r must follow the turning normal: it stays orthogonal to n (the old,
    unturned history would lean into n by sin(phi), here > 0.2) and grows by the bending spin.
    The springs are soft enough that the loads leave the free motion unchanged."""
    r = 1e-3
    mat = td.Material(k_n=1e-3, gamma_n=0.0, k_r=1e-14, gamma_r=0.0, mu_r=1.0)
    sim = td.Simulation(mat, td.Effects(tangential=False, rolling="sds", gravity=None), dt=1e-5)
    d = 2 * r - 0.1 * r                           # overlap 0.1 R: they touch for ~18 degrees
    omega, b = 30.0, 5.0                           # turn of the pair, bending spin [rad/s]
    sim.add_particles([[d / 2, 0, 0], [-d / 2, 0, 0]],
                      velocity=[[0, omega * d / 2, 0], [0, -omega * d / 2, 0]],
                      angular_velocity=[[0, b, omega], [0, -b, omega]])
    with pytest.warns(UserWarning, match="overlapping"):    # the 10 % overlap is deliberate
        sim.step(799)
    p = sim.snapshot()["position"]
    n = (p[0] - p[1]) / np.linalg.norm(p[0] - p[1])    # the normal the next step's loads use
    sim.step(1)
    theta = sim.pool.dense("theta_r")[0, 0]
    phi = math.atan2(n[1], n[0])
    assert math.sin(phi) > 0.2 and np.linalg.norm(p[0] - p[1]) < 2 * r
    assert abs(theta @ n) < 1e-12 * np.linalg.norm(theta)
    # |omega_roll| = 2 b cos(phi(t)) with tan(phi) = omega t (free flight of the two centres)
    t = sim.time
    expected = 2 * b * math.asinh(omega * t) / omega
    assert np.linalg.norm(theta) == pytest.approx(expected, rel=1e-3)


def test_twisting_spring_below_its_cap_is_a_torsion_spring():
    """Below its cap the twisting law is a torsion spring: a grain twisted on a plane by an
    initial spin oscillates at sqrt(k_tw / I) about n (the plane is a partner of infinite inertia)."""
    mat = td.Material(k_tw=1e-6, gamma_tw=0.0, mu_tw=1e-3)
    g = 9.81
    sim = td.Simulation(mat, td.Effects(twisting="sds", gravity=(0, 0, -g)), dt=td.dt_fraction(mat, 50))
    sim.add_wall(td.PlaneWall())
    delta = mat.mass() * g / mat.k_n
    w0 = 0.5
    sim.add_particles([[0, 0, mat.radius - delta]], angular_velocity=[[0, 0, w0]])
    omega_tw = math.sqrt(mat.k_tw / mat.inertia())
    assert mat.k_tw * w0 / omega_tw < mat.mu_tw * mat.mass() * g     # the peak stays below the cap
    quarter = int(round(0.5 * math.pi / omega_tw / sim.dt))
    sim.step(2 * quarter)                          # half a period: the spin has reversed
    assert sim.snapshot()["angular_velocity"][0, 2] == pytest.approx(-w0, rel=2e-3)


def test_twisting_is_compiled_out_by_default_and_has_no_history():
    sim = td.Simulation(td.Material(), td.Effects())
    sim.add_particles([[0, 0, 0], [0.001995, 0, 0]])
    sim.step(1)
    assert sim.pool.theta_tw is None and not td.Effects().twisting_history


@pytest.mark.parametrize("wall_mu", [0.1, 0.3])
def test_oblique_impact_on_a_wall_follows_the_walls_own_friction(wall_mu):
    """Gross sliding (tan 80 deg > 3.5 mu (1 + e)): v_x = v_t - mu_w (1 + e_w) v_n and
    omega_y = 2.5 mu_w (1 + e_w) v_n / R, with the wall's mu and its own restitution
    (its k_n and gamma_n, partner mass infinite) -- not the grains' mu = 0.5."""
    grains = td.Material()
    wall = dataclasses.replace(grains, mu=wall_mu, k_n=2e4, gamma_n=5e-3)
    speed, angle = 0.2, math.radians(80.0)
    res = wall_impact(grains, td.Effects(rolling=None), speed=speed, angle_deg=80.0,
                      dt=td.dt_fraction(grains, 200), wall_material=wall)
    m = grains.mass()
    zeta = wall.gamma_n / (2 * math.sqrt(m * wall.k_n))
    e_w = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    v_n, v_t = speed * math.cos(angle), speed * math.sin(angle)
    assert res.normal_restitution == pytest.approx(e_w, abs=2e-4)     # 1 - e_w = 0.036
    assert res.tangential_velocity == pytest.approx(v_t - wall_mu * (1 + e_w) * v_n, rel=1e-4)
    assert res.spin == pytest.approx(2.5 * wall_mu * (1 + e_w) * v_n / grains.radius, rel=1e-3)


def test_drum_material_applies_to_its_shell():
    """A grain resting on a still drum's shell under a frictionless drum material slides
    freely along it: a horizontal push is kept (mu_w = 0), where the grains' mu would stop it."""
    grains = td.Material()
    slippery = dataclasses.replace(grains, mu=0.0)
    results = {}
    for name, wall_mat in (("own", slippery), ("grains'", None)):
        sim = td.Simulation(grains, td.Effects(rolling=None), dt=td.dt_fraction(grains, 50))
        sim.add_wall(td.Drum(axis=(0, 1, 0), radius=0.025, length=0.01, material=wall_mat))
        rho = 0.025 - grains.radius + grains.mass() * 9.81 / grains.k_n
        sim.add_particles([[0, 0, -rho]], velocity=[[0, 0.01, 0]])     # along the axis
        sim.step(2000)
        results[name] = sim.snapshot()["velocity"][0, 1]
    assert results["own"] == pytest.approx(0.01, rel=1e-9)
    assert results["grains'"] < 0.009


def test_a_stiff_wall_material_tightens_the_stability_bound():
    grains = td.Material()
    dt = td.dt_fraction(grains, 10)
    stiff = dataclasses.replace(grains, k_n=grains.k_n * 1e3)
    # grain on the wall: w^2 = k_n / m, bound 2 / w (undamped part dominates)
    bound = td.model.timestep.critical_dt(grains, td.Effects(), walls=[stiff])
    assert bound == pytest.approx(min(td.model.timestep.critical_dt(grains),
                                      2 / math.sqrt(stiff.k_n / grains.mass())), rel=1e-2)
    sim = td.Simulation(grains, dt=dt)
    with pytest.raises(ValueError, match="stability bound"):
        sim.add_wall(td.PlaneWall(material=stiff))


def test_wall_material_and_twisting_survive_a_checkpoint(tmp_path):
    """Save and resume mid-run: with a wall material and twisting on, the resumed run follows
    the uninterrupted one to the bit, and the twisting histories are those saved."""
    grains = td.Material(radius=1e-3)
    wall = dataclasses.replace(grains, mu=0.2, k_tw=1e-6, mu_tw=1e-5)
    fx = td.Effects(twisting="sds")
    rng = np.random.default_rng(3)

    def make():
        sim = td.Simulation(grains, fx, dt=td.dt_fraction(grains, 50))
        sim.add_wall(td.Drum(axis=(0, 1, 0), radius=0.01, length=0.006, angular_velocity=3.0, material=wall))
        rho = 0.01 - grains.radius + grains.mass() * 9.81 / grains.k_n   # resting on the shell
        pos = np.array([[rho * math.sin(a), y, -rho * math.cos(a)]
                        for a in np.radians([-40, -20, 0, 20, 40]) for y in (-0.0015, 0.0015)])
        sim.add_particles(pos, angular_velocity=rng.normal(0, 20, pos.shape))
        return sim

    a = make()
    a.step(300)
    path = str(tmp_path / "c.npz")
    a.save(path)
    b = td.Simulation.load(path)
    assert b.walls[0].material == wall
    np.testing.assert_array_equal(b._wall_set.theta_tw.to_numpy(), a._wall_set.theta_tw.to_numpy())
    assert np.any(a._wall_set.theta_tw.to_numpy() != 0)
    a.step(300)
    b.step(300)
    for q in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(a.snapshot()[q], b.snapshot()[q])


@pytest.mark.parametrize("name", ["k_tw", "gamma_tw", "mu_tw"])
def test_negative_twisting_coefficients_are_refused(name):
    with pytest.raises(ValueError, match=name):
        td.Material(**{name: -1.0})


def test_bad_wall_materials_are_refused():
    with pytest.raises(TypeError, match="material"):
        td.PlaneWall(material={"mu": 0.1})
    with pytest.raises(TypeError, match="material"):
        td.Drum(material=0.3)
    with pytest.raises(ValueError, match="twisting"):
        td.Effects(twisting="marshall")
    sim = td.Simulation(td.Material())
    with pytest.raises(ValueError, match="density"):
        sim.add_wall(td.PlaneWall(material=td.Material(density=7800.0)))
    # the grains' own density and radius, or the defaults left alone, are fine
    small = td.Material(radius=5e-4)
    sim = td.Simulation(small, dt=td.dt_fraction(small, 50))
    sim.add_wall(td.PlaneWall(material=td.Material(mu=0.2)))
    sim.add_wall(td.PlaneWall(point=(0, 0, 1), normal=(0, 0, -1), material=dataclasses.replace(small, mu=0.1)))


def test_drum_end_walls_can_have_a_material_of_their_own():
    """An oblique hit on a still drum's end wall, far from the shell, follows the end wall's
    mu (0.1), not the shell's (the grains', 0.5): v_t after = v_t - mu (1 + e) v_n."""
    grains = td.Material()
    glass = dataclasses.replace(grains, mu=0.1)
    dt = td.dt_fraction(grains, 200)
    sim = td.Simulation(grains, td.Effects(rolling=None, gravity=None), dt=dt)
    sim.add_wall(td.Drum(axis=(0, 1, 0), radius=0.025, length=0.01, end_wall_material=glass))
    speed, angle = 0.2, math.radians(80.0)
    v_n, v_t = speed * math.cos(angle), speed * math.sin(angle)
    sim.add_particles([[0, -0.005 + grains.radius + 2.5 * dt * v_n, 0]], velocity=[[v_t, -v_n, 0]])
    sim.step(int(3 * math.pi * math.sqrt(grains.mass() / grains.k_n) / dt))
    v = sim.snapshot()["velocity"][0]
    e = v[1] / v_n
    assert 0.99 < e < 1.0
    assert v[0] == pytest.approx(v_t - glass.mu * (1 + e) * v_n, rel=1e-4)
