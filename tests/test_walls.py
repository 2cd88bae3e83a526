"""Grain-wall contacts against closed forms: resting, sliding into rolling, drums."""
import math

import numpy as np
import pytest

import taichi_dem as td
from helpers import fitted_acceleration

G = 9.81


def one_grain_on_plane(mat, fx, velocity=(0, 0, 0), spin=(0, 0, 0), overlap=None, dt=None):
    m = mat.mass()
    delta = m * G / mat.k_n if overlap is None else overlap
    sim = td.Simulation(mat, fx, dt=dt or td.dt_fraction(mat, 50))
    sim.add_wall(td.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1)))
    sim.add_particles([[0.0, 0.0, mat.radius - delta]], velocity=[velocity], angular_velocity=[spin])
    return sim


@pytest.mark.parametrize("limit_damping", [True, False])
def test_grain_settles_on_plane_at_overlap_mg_over_kn(limit_damping):
    # zeta = 0.5 for the wall contact so that it settles in ~1000 steps
    mat = td.Material(gamma_n=2 * 0.5 * math.sqrt(td.Material().mass() * 1e4))
    fx = td.Effects(gravity=(0, 0, -G), limit_damping=limit_damping)
    sim = one_grain_on_plane(mat, fx, overlap=0.0)
    sim.step(3000)
    snap = sim.snapshot()
    overlap = mat.radius - snap["position"][0, 2]
    assert overlap == pytest.approx(mat.mass() * G / mat.k_n, rel=1e-9)
    assert np.all(np.abs(snap["velocity"]) < 1e-12)


def test_sliding_grain_decelerates_at_mu_g_then_rolls_at_five_sevenths():
    mat = td.Material()
    fx = td.Effects(rolling=None, gravity=(0, 0, -G))
    v0 = 0.1
    sim = one_grain_on_plane(mat, fx, velocity=(v0, 0, 0))
    m, inertia, r = mat.mass(), mat.inertia(), mat.radius
    t_slip = 2 * v0 / (7 * mat.mu * G)
    # sliding phase: v = v0 - mu g t, omega = 5 mu g t / (2 R)
    sim.step(int(0.5 * t_slip / sim.dt))
    s = sim.snapshot()
    assert s["velocity"][0, 0] == pytest.approx(v0 - mat.mu * G * sim.time, rel=1e-3)
    assert s["angular_velocity"][0, 1] == pytest.approx(2.5 * mat.mu * G * sim.time / r, rel=1e-3)
    # friction acts at distance R from the centre, so m R v + I omega_y is kept exactly
    q0 = m * r * v0
    assert m * r * s["velocity"][0, 0] + inertia * s["angular_velocity"][0, 1] == pytest.approx(q0, rel=1e-12)
    # rolling: no slip, v = 5/7 v0 (averaged over the tangential spring's ringing)
    sim.step(int(0.5 * t_slip / sim.dt) + 200)
    vs, ws = [], []
    for _ in range(50):
        sim.step(10)
        s = sim.snapshot()
        vs.append(s["velocity"][0, 0])
        ws.append(s["angular_velocity"][0, 1])
        assert m * r * vs[-1] + inertia * ws[-1] == pytest.approx(q0, rel=1e-12)
    assert np.mean(vs) == pytest.approx(5 / 7 * v0, rel=1e-3)
    assert np.mean(ws) * r == pytest.approx(5 / 7 * v0, rel=1e-3)


def test_rolling_resistance_decelerates_a_rolling_grain_at_five_sevenths_mu_r_g():
    mat = td.Material()
    fx = td.Effects(rolling="sds", gravity=(0, 0, -G))
    v0 = 0.05
    sim = one_grain_on_plane(mat, fx, velocity=(v0, 0, 0), spin=(0, v0 / mat.radius, 0))
    sim.step(2000)                         # rolling spring winds up to its cap
    slope = fitted_acceleration(sim, 40, 100)
    assert slope == pytest.approx(-5 / 7 * mat.mu_r * G, rel=2e-2)


def test_viscous_rolling_torque_is_eta_r_omega_roll_on_a_plane():
    """A grain spinning in place about a horizontal axis, without friction (no sliding torque):
    I dw/dt = -eta_r w. About the plane's normal (a twist) the rolling law gives nothing."""
    mat = td.Material(eta_r=2e-9)
    fx = td.Effects(tangential=False, rolling="viscous", gravity=(0, 0, -G))
    sim = one_grain_on_plane(mat, fx, spin=(0, 100.0, 0))
    n = 5000
    sim.step(n)
    w = sim.snapshot()["angular_velocity"][0, 1]
    # symplectic Euler on w' = -(eta_r / I) w: w_n = w_0 (1 - h eta_r / I)^n
    assert w == pytest.approx(100.0 * (1 - sim.dt * mat.eta_r / mat.inertia()) ** n, rel=1e-9)
    sim = one_grain_on_plane(mat, fx, spin=(0, 0, 100.0))
    sim.step(n)
    assert np.all(sim.snapshot()["angular_velocity"][0] == [0.0, 0.0, 100.0])


@pytest.mark.parametrize("rolling", ["sds", "viscous"])
def test_grain_spinning_about_the_normal_keeps_its_spin_without_twisting(rolling):
    """Rolling resistance acts on the bending part only: a spin about the plane normal meets
    no resistance from it (friction gives none either: the contact point does not slide)."""
    mat = td.Material()
    sim = one_grain_on_plane(mat, td.Effects(rolling=rolling, gravity=(0, 0, -G)), spin=(0, 0, 50.0))
    sim.step(3000)
    assert np.all(sim.snapshot()["angular_velocity"][0] == [0.0, 0.0, 50.0])


def test_twisting_decelerates_a_spinning_grain_at_mu_tw_fn_over_i():
    """Twisting on: once the twisting spring slips, I dw/dt = -mu_tw |F_n| = -mu_tw m g."""
    mat = td.Material()
    sim = one_grain_on_plane(mat, td.Effects(twisting="sds", gravity=(0, 0, -G)), spin=(0, 0, 50.0))
    sim.step(500)                          # the spring winds up to its cap within ~1e-4 s
    w0, t0 = sim.snapshot()["angular_velocity"][0, 2], sim.time
    sim.step(3000)
    w1, t1 = sim.snapshot()["angular_velocity"][0, 2], sim.time
    expected = mat.mu_tw * mat.mass() * G / mat.inertia()
    assert (w0 - w1) / (t1 - t0) == pytest.approx(expected, rel=1e-6)


def drum_with_one_grain(mat, fx, omega, angle, spin):
    drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.025, length=0.01, angular_velocity=omega)
    sim = td.Simulation(mat, fx, dt=td.dt_fraction(mat, 50))
    sim.add_wall(drum)
    rho = drum.radius - mat.radius + mat.mass() * G * math.cos(angle) / mat.k_n
    sim.add_particles([[-rho * math.sin(angle), 0.0, -rho * math.cos(angle)]],
                      angular_velocity=[[0.0, spin, 0.0]])
    return sim, drum


def test_grain_in_rotating_drum_is_carried_along_by_friction():
    mat = td.Material()
    omega = math.pi
    # the drum bottom moves towards -x; friction drags the grain that way and spins it up
    sim, _ = drum_with_one_grain(mat, td.Effects(rolling=None), omega, 0.0, 0.0)
    sim.step(3000)
    s = sim.snapshot()
    assert s["velocity"][0, 0] < 0 and s["position"][0, 0] < 0
    assert s["angular_velocity"][0, 1] > 0
    # without friction nothing carries it
    sim, _ = drum_with_one_grain(mat, td.Effects(tangential=False, rolling=None), omega, 0.0, 0.0)
    sim.step(3000)
    s = sim.snapshot()
    assert abs(s["position"][0, 0]) < 1e-15 and np.all(s["angular_velocity"] == 0)


def test_rolling_resistance_holds_grain_in_drum_at_atan_mu_r():
    """Steady rolling in a drum: friction R F_t balances the rolling torque mu_r N R
    (R* = R at a wall), so the grain sits at tan(theta) = mu_r up the rising side,
    spinning so that its contact point moves with the wall: omega = Omega R_d / R."""
    mat = td.Material()
    omega = math.pi
    theta = math.atan(mat.mu_r)
    sim, drum = drum_with_one_grain(mat, td.Effects(rolling="sds"), omega, theta,
                                    omega * 0.025 / mat.radius)
    angles, spins = [], []
    for _ in range(100):
        sim.step(100)
        p = sim.snapshot()
        angles.append(math.atan2(-p["position"][0, 0], -p["position"][0, 2]))
        spins.append(p["angular_velocity"][0, 1])
    assert np.mean(angles[20:]) == pytest.approx(theta, rel=0.05)
    assert np.max(np.abs(np.array(angles[20:]) - theta)) < 0.2 * theta
    assert np.mean(spins[20:]) == pytest.approx(omega * drum.radius / mat.radius, rel=1e-2)
