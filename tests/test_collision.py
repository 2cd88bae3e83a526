"""Head-on collision of two equal grains against the closed form (docs/model.md, "Time step")."""

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.analysis.collision import head_on


def reduced_mass(mat):
    """m* = m / 2 of two equal grains, m = 4/3 pi rho R^3 (written out, not the library's)."""
    return 0.5 * 4 / 3 * np.pi * mat.density * mat.radius**3


def closed_form(mat):
    """Restitution and duration of the linear spring-dashpot collision, derived here."""
    m_star = reduced_mass(mat)
    omega_0 = np.sqrt(mat.k_n / m_star)
    zeta = mat.gamma_n / (2 * np.sqrt(m_star * mat.k_n))
    omega_d = omega_0 * np.sqrt(1 - zeta**2)
    return np.exp(-zeta * omega_0 * np.pi / omega_d), np.pi / omega_d


def clamped_closed_form(mat):
    """Restitution and duration with the tensile clamp, derived here.

    The overlap follows x = (v0/w_d) exp(-a t) sin(w_d t) (a = zeta w_0) until
    the force k x + gamma x' first reaches zero, at w_d t* = pi - atan(2 zeta
    sqrt(1 - zeta^2) / (1 - 2 zeta^2)); then the grains fly apart freely at
    x'(t*), and the overlap closes after x(t*) / |x'(t*)|.
    """
    m_star = reduced_mass(mat)
    w0 = np.sqrt(mat.k_n / m_star)
    zeta = mat.gamma_n / (2 * np.sqrt(m_star * mat.k_n))
    wd = w0 * np.sqrt(1 - zeta**2)
    a = zeta * w0
    t_star = (np.pi - np.arctan(2 * zeta * np.sqrt(1 - zeta**2) / (1 - 2 * zeta**2))) / wd
    x = np.exp(-a * t_star) * np.sin(wd * t_star) / wd                        # per unit v0
    xdot = np.exp(-a * t_star) * (np.cos(wd * t_star) - a / wd * np.sin(wd * t_star))
    return abs(xdot), t_star + x / abs(xdot)


@pytest.mark.parametrize("gamma_n, k", [(1e-3, 50), (0.1, 200)])
def test_restitution_and_duration_match_closed_form(gamma_n, k):
    """Table 1 (zeta = 0.002) at t_c/50; strong damping (zeta = 0.22) needs t_c/200,
    since the explicit dashpot of symplectic Euler is first-order accurate.

    The dissipated part 1 - e (6.8e-3 for Table 1) is held to 1 %, so that the dashpot
    is checked, not only the spring: e alone to 0.5 % would pass any gamma_n from 27 %
    to 173 % of Table 1's. The discretisation error of 1 - e at these steps is 4e-4
    (Table 1) and 3.6e-3 (strong damping) of it, with head_on's contact starting half
    way between two steps (at other onsets it is up to +-3e-3 at t_c/50, and 2/k when
    the grains touch exactly at a step: the dashpot then acts one step more)."""
    mat = td.Material(gamma_n=gamma_n)
    e, t_c = closed_form(mat)
    assert td.restitution(mat) == pytest.approx(e, rel=1e-12)
    assert td.contact_time(mat) == pytest.approx(t_c, rel=1e-12)
    fx = td.Effects(limit_damping=False)
    res = head_on(mat, fx, dt=t_c / k, precision="f64")
    assert res.restitution == pytest.approx(e, rel=5e-3)
    assert 1 - res.restitution == pytest.approx(1 - e, rel=1e-2)
    assert res.contact_time == pytest.approx(t_c, rel=5e-3)
    # the contact really happened: the peak overlap of x = (v/w_d) exp(-a t) sin(w_d t),
    # reached where tan(w_d t) = w_d / a, to the same 0.5 %
    w0 = np.sqrt(mat.k_n / reduced_mass(mat))
    zeta = mat.gamma_n / (2 * np.sqrt(reduced_mass(mat) * mat.k_n))
    a = zeta * w0
    wd = w0 * np.sqrt(1 - zeta**2)
    t_peak = np.arctan2(wd, a) / wd
    peak = 0.2 / wd * np.exp(-a * t_peak) * np.sin(wd * t_peak)
    assert res.max_overlap == pytest.approx(peak, rel=5e-3)


def test_tensile_clamp_matches_its_own_closed_form():
    """With the clamp the dashpot cannot pull: the grains leave faster than with the
    literal law, as the clamped closed form says."""
    mat = td.Material(gamma_n=0.1)
    e_clamped, t_clamped = clamped_closed_form(mat)
    e_literal, _ = closed_form(mat)
    assert e_clamped > e_literal * 1.05
    dt = td.contact_time(mat) / 200
    clamped = head_on(mat, td.Effects(limit_damping=True), dt=dt)
    assert clamped.restitution == pytest.approx(e_clamped, rel=5e-3)
    assert 1 - clamped.restitution == pytest.approx(1 - e_clamped, rel=1e-2)
    assert clamped.contact_time == pytest.approx(t_clamped, rel=5e-3)
    # Table 1's weak damping: the clamp changes almost nothing; 1 - e to 1 % (its
    # discretisation error at t_c/50 is 1.8e-3 of it)
    e1, t1 = clamped_closed_form(td.Material())
    table1 = head_on(td.Material(), td.Effects(limit_damping=True))
    assert 1 - table1.restitution == pytest.approx(1 - e1, rel=1e-2)
    assert table1.contact_time == pytest.approx(t1, rel=5e-3)


def test_f32_and_f64_give_the_same_collision_to_f32_precision():
    mat = td.Material(gamma_n=0.05)
    r64 = head_on(mat, precision="f64")
    r32 = head_on(mat, precision="f32")
    assert r32.steps == r64.steps
    # f32 rounds positions (~1e-3 m) to ~1e-10 m, against a peak overlap of ~4.5e-6 m;
    # over ~50 steps that error random-walks to ~10 x eps32 x (1e-3 / 4.5e-6)
    tol = float(10 * np.finfo(np.float32).eps * mat.radius / r64.max_overlap)
    assert r32.restitution == pytest.approx(r64.restitution, rel=tol)
    assert r32.contact_time == pytest.approx(r64.contact_time, rel=tol)


def test_collision_far_from_origin_in_f64_is_unchanged():
    near = head_on(precision="f64")
    far = head_on(precision="f64", origin=(10.0, -3.0, 7.0))
    assert far.restitution == pytest.approx(near.restitution, rel=1e-6)


@pytest.mark.filterwarnings("ignore:1 pairs of grains start overlapping")
def test_momentum_exchange_is_symmetric_to_the_bit():
    """Each pair is evaluated by both grains with mirrored signs: F_ji = -F_ij exactly."""
    mat = td.Material()
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50))
    r = mat.radius
    sim.add_particles([[-r, 0.0, 0.0], [r - 3e-5, 2e-4, 1e-4]],
                      velocity=[[0.1, 0.03, -0.02], [-0.1, 0.0, 0.05]],
                      angular_velocity=[[10.0, -20.0, 5.0], [0.0, 30.0, -7.0]])
    for _ in range(20):
        sim.step(1)
        snap = sim.snapshot()
        assert np.any(snap["force"][0] != 0)
        np.testing.assert_array_equal(snap["force"][0], -snap["force"][1])
