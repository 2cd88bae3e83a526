"""Each contact law alone, against cases derived by hand (docs/model.md, eqs. 1-6, twisting)."""
import math

import numpy as np
import pytest
import taichi as ti

from taichi_dem.laws.normal import normal_force
from taichi_dem.laws.rolling import bending, rolling_torque_sds, rolling_torque_viscous
from taichi_dem.laws.tangential import rotate_into_plane, tangential_force
from taichi_dem.laws.twisting import twisting_torque_sds

vec3 = ti.types.vector(3, ti.f64)
_made = [None, None]     # the Taichi runtime and its output field (each test starts a new runtime)


def _out():
    """Two 3-vectors the kernels write their results into, made once per Taichi runtime."""
    runtime = ti.lang.impl.get_runtime()
    if _made[0] is not runtime:
        _made[:] = runtime, ti.Vector.field(3, ti.f64, shape=2)
    return _made[1]


@ti.kernel
def _tangential(o: ti.template(), xi: vec3, v_t: vec3, n: vec3, f_n: ti.f64, k_t: ti.f64,
                gamma_t: ti.f64, mu: ti.f64, dt: ti.f64):
    f, x = tangential_force(xi, v_t, n, f_n, k_t, gamma_t, mu, dt)
    o[0] = f
    o[1] = x


@ti.kernel
def _rotate(o: ti.template(), xi: vec3, n: vec3):
    o[0] = rotate_into_plane(xi, n)


@ti.kernel
def _rolling(o: ti.template(), theta: vec3, w: vec3, n: vec3, f_n: ti.f64, r_star: ti.f64, k_r: ti.f64,
             gamma_r: ti.f64, mu_r: ti.f64, dt: ti.f64):
    # as the contact response calls it: the bending part of the relative spin
    t, th = rolling_torque_sds(theta, bending(w, n), n, f_n, r_star, k_r, gamma_r, mu_r, dt)
    o[0] = t
    o[1] = th


@ti.kernel
def _viscous(o: ti.template(), w: vec3, n: vec3, eta_r: ti.f64):
    o[0] = rolling_torque_viscous(bending(w, n), eta_r)


@ti.kernel
def _twisting(theta: ti.f64, w: ti.f64, f_n: ti.f64, k_tw: ti.f64, gamma_tw: ti.f64, mu_tw: ti.f64,
              dt: ti.f64) -> ti.types.vector(2, ti.f64):
    m, th = twisting_torque_sds(theta, w, f_n, k_tw, gamma_tw, mu_tw, dt)
    return ti.Vector([m, th])


@ti.kernel
def _normal(delta: ti.f64, v_n: ti.f64, k_n: ti.f64, gamma_n: ti.f64, clamp: ti.template()) -> ti.f64:
    return normal_force(delta, v_n, k_n, gamma_n, clamp)


def tangential(xi, v_t, n=(0, 0, 1), f_n=1.0, k_t=6e3, gamma_t=1e-3, mu=0.5, dt=0.0):
    o = _out()
    _tangential(o, vec3(xi), vec3(v_t), vec3(n), f_n, k_t, gamma_t, mu, dt)
    return o[0].to_numpy(), o[1].to_numpy()


def test_normal_force_is_spring_plus_dashpot_and_clamped_at_zero():
    # approaching (v_n < 0): both terms push apart
    assert _normal(1e-6, -0.1, 1e4, 1e-3, False) == pytest.approx(1e4 * 1e-6 + 1e-3 * 0.1, rel=1e-15)
    # separating fast with a small overlap: the literal law pulls, the clamped law gives zero
    assert _normal(1e-9, 0.1, 1e4, 1e-3, False) == pytest.approx(1e-5 - 1e-4, rel=1e-12)
    assert _normal(1e-9, 0.1, 1e4, 1e-3, True) == 0.0


def test_tangential_spring_in_stick_is_minus_k_t_xi():
    xi = np.array([2e-6, -1e-6, 0.0])
    f, new_xi = tangential(xi, (0, 0, 0))
    np.testing.assert_allclose(f, -6e3 * xi, rtol=1e-15)
    np.testing.assert_allclose(new_xi, xi, rtol=1e-15)


def test_tangential_dashpot_and_spring_oppose_sliding():
    v_t = np.array([0.2, 0.0, 0.0])
    f, xi = tangential((0, 0, 0), v_t, dt=1e-6, f_n=10.0)
    # xi = v_t dt, F = -k_t v_t dt - gamma_t v_t: along -x, and F . v_t < 0
    np.testing.assert_allclose(xi, v_t * 1e-6, rtol=1e-15)
    np.testing.assert_allclose(f, -6e3 * v_t * 1e-6 - 1e-3 * v_t, rtol=1e-14)
    assert f @ v_t < 0


def test_coulomb_cap_keeps_trial_direction_and_resets_spring():
    xi = np.array([1e-3, 1e-3, 0.0])          # |k_t xi| = 8.5 N >> mu F_n = 0.05 N
    v_t = np.array([0.0, -0.01, 0.0])
    f_n, mu, k_t, gamma_t = 0.1, 0.5, 6e3, 1e-3
    f, new_xi = tangential(xi, v_t, f_n=f_n, k_t=k_t, gamma_t=gamma_t, mu=mu)
    trial = -k_t * xi - gamma_t * v_t
    np.testing.assert_allclose(np.linalg.norm(f), mu * f_n, rtol=1e-14)
    np.testing.assert_allclose(f / np.linalg.norm(f), trial / np.linalg.norm(trial), rtol=1e-14)
    # reset: the spring now reproduces the capped force with this v_t
    np.testing.assert_allclose(new_xi, -(f + gamma_t * v_t) / k_t, rtol=1e-14)
    np.testing.assert_allclose(-k_t * new_xi - gamma_t * v_t, f, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("ratio", [0.99, 1.01])
def test_coulomb_cap_acts_exactly_above_mu_fn(ratio):
    # a spring history whose trial force is 1 % below or above mu F_n = 0.05 N: the first is
    # the spring force itself (the contact sticks), the second is cut to the cap
    f_n, mu, k_t = 0.1, 0.5, 6e3
    xi = np.array([ratio * mu * f_n / k_t, 0.0, 0.0])
    f, new_xi = tangential(xi, (0, 0, 0), f_n=f_n, k_t=k_t, mu=mu)
    if ratio < 1:
        np.testing.assert_allclose(f, -k_t * xi, rtol=1e-15)
        np.testing.assert_allclose(new_xi, xi, rtol=1e-15)
    else:
        np.testing.assert_allclose(f, [-mu * f_n, 0, 0], rtol=1e-14)
        np.testing.assert_allclose(new_xi, [mu * f_n / k_t, 0, 0], rtol=1e-14)


@pytest.mark.parametrize("ratio", [0.99, 1.01])
def test_rolling_cap_acts_exactly_above_mu_r_fn_rstar(ratio):
    o = _out()
    f_n, r_star, mu_r, k_r = 0.01, 5e-4, 0.05, 1e-6          # cap = 2.5e-7 N m
    theta = np.array([0.0, 0.0, ratio * mu_r * f_n * r_star / k_r])
    _rolling(o, vec3(theta), vec3(0, 0, 0), vec3(1, 0, 0), f_n, r_star, k_r, 1e-8, mu_r, 1e-6)
    tau, th = o[0].to_numpy(), o[1].to_numpy()
    expected = -k_r * theta if ratio < 1 else np.array([0, 0, -mu_r * f_n * r_star])
    np.testing.assert_allclose(tau, expected, rtol=1e-14)
    np.testing.assert_allclose(th, -tau / k_r, rtol=1e-14)


def test_zero_trial_force_gives_zero_force_without_nan():
    f, xi = tangential((0, 0, 0), (0, 0, 0), f_n=0.0)
    assert np.all(f == 0) and np.all(xi == 0)
    o = _out()
    _rolling(o, vec3(0, 0, 0), vec3(0, 0, 0), vec3(1, 0, 0), 0.0, 1e-3, 1e-6, 1e-8, 0.05, 1e-6)
    assert np.all(o[0].to_numpy() == 0) and np.all(o[1].to_numpy() == 0)


def test_history_rotated_into_new_frame_keeps_its_length():
    xi = np.array([3e-6, 0.0, 0.0])
    # the contact normal has turned by 30 degrees in the x-z plane
    a = math.radians(30)
    n = np.array([math.sin(a), 0.0, math.cos(a)])
    o = _out()
    _rotate(o, vec3(xi), vec3(n))
    rotated = o[0].to_numpy()
    assert abs(rotated @ n) < 1e-20
    np.testing.assert_allclose(np.linalg.norm(rotated), np.linalg.norm(xi), rtol=1e-14)
    np.testing.assert_allclose(rotated / np.linalg.norm(rotated), [math.cos(a), 0, -math.sin(a)], rtol=1e-14)
    # a history along the normal has no in-plane part: it becomes zero, not NaN
    _rotate(o, vec3(0, 0, 1e-6), vec3(0, 0, 1))
    assert np.all(o[0].to_numpy() == 0)


def test_rolling_torque_capped_at_mu_r_fn_rstar():
    o = _out()
    n = (1.0, 0.0, 0.0)
    theta = np.array([0.0, 0.0, 1.0])            # in the tangent plane; k_r theta = 1e-6 N m
    f_n, r_star, mu_r = 0.01, 5e-4, 0.05          # cap = 2.5e-7 N m
    _rolling(o, vec3(theta), vec3(0, 0, 0), vec3(n), f_n, r_star, 1e-6, 1e-8, mu_r, 1e-6)
    tau, th = o[0].to_numpy(), o[1].to_numpy()
    np.testing.assert_allclose(tau, [0, 0, -mu_r * f_n * r_star], rtol=1e-14)
    np.testing.assert_allclose(th, -tau / 1e-6, rtol=1e-14)
    # below the cap: the spring-dashpot torque of eq. (5)
    w = np.array([0.0, 2.0, 0.0])
    _rolling(o, vec3(0, 0, 1e-3), vec3(w), vec3(n), 10.0, r_star, 1e-6, 1e-8, mu_r, 1e-6)
    theta_new = np.array([0, 0, 1e-3]) + w * 1e-6
    np.testing.assert_allclose(o[0].to_numpy(), -1e-6 * theta_new - 1e-8 * w, rtol=1e-14)


def test_rolling_ignores_twist_about_the_normal():
    # omega_rel = twist (3 rad/s about n) + bending (2 rad/s about y): only the bending acts,
    # and the spring grows by the bending part alone
    o = _out()
    n = np.array([1.0, 0.0, 0.0])
    w = np.array([3.0, 2.0, 0.0])
    k_r, gamma_r, dt = 1e-6, 1e-8, 1e-6
    _rolling(o, vec3(0, 0, 0), vec3(w), vec3(n), 10.0, 5e-4, k_r, gamma_r, 0.05, dt)
    roll = np.array([0.0, 2.0, 0.0])
    np.testing.assert_allclose(o[1].to_numpy(), roll * dt, rtol=1e-15)
    np.testing.assert_allclose(o[0].to_numpy(), -k_r * roll * dt - gamma_r * roll, rtol=1e-14)
    # pure twist: no rolling torque at all, viscous or sds
    _rolling(o, vec3(0, 0, 0), vec3(5.0 * n), vec3(n), 10.0, 5e-4, k_r, gamma_r, 0.05, dt)
    assert np.all(o[0].to_numpy() == 0) and np.all(o[1].to_numpy() == 0)
    _viscous(o, vec3(5.0 * n), vec3(n), 2e-8)
    assert np.all(o[0].to_numpy() == 0)


def test_rolling_history_is_turned_into_the_tangent_plane_keeping_its_length():
    # a spring angle left over from the old normal: the normal has since turned by 30 degrees
    o = _out()
    a = math.radians(30)
    n = np.array([math.sin(a), 0.0, math.cos(a)])
    theta = np.array([2e-3, 0.0, 0.0])
    k_r = 1e-6
    _rolling(o, vec3(theta), vec3(0, 0, 0), vec3(n), 10.0, 5e-4, k_r, 0.0, 0.05, 1e-6)
    turned = o[1].to_numpy()
    np.testing.assert_allclose(turned, 2e-3 * np.array([math.cos(a), 0, -math.sin(a)]), rtol=1e-13)
    assert abs(turned @ n) < 1e-18
    np.testing.assert_allclose(o[0].to_numpy(), -k_r * turned, rtol=1e-14)


def test_viscous_rolling_is_linear_in_the_bending_spin():
    o = _out()
    _viscous(o, vec3(1.0, -2.0, 3.0), vec3(0, 0, 1), 2e-8)
    np.testing.assert_allclose(o[0].to_numpy(), [-2e-8, 4e-8, 0.0], rtol=1e-15)


def test_twisting_spring_dashpot_below_the_cap():
    k_tw, gamma_tw, dt = 3e-7, 5e-14, 1e-6
    m, th = _twisting(1e-4, 2.0, 1.0, k_tw, gamma_tw, 1e-5, dt)
    theta = 1e-4 + 2.0 * dt
    assert th == pytest.approx(theta, rel=1e-15)
    assert m == pytest.approx(-k_tw * theta - gamma_tw * 2.0, rel=1e-14)


def test_twisting_cap_is_mu_tw_fn_with_the_trial_sign_and_spring_reset():
    k_tw, gamma_tw, mu_tw, f_n, w = 3e-7, 5e-14, 1e-5, 0.01, -4.0   # cap 1e-7 N m; trial +3e-7
    m, th = _twisting(-1.0, w, f_n, k_tw, gamma_tw, mu_tw, 1e-6)
    assert m == pytest.approx(mu_tw * f_n, rel=1e-14)
    assert th == pytest.approx(-(m + gamma_tw * w) / k_tw, rel=1e-14)
    m, th = _twisting(0.0, 0.0, 0.0, k_tw, gamma_tw, mu_tw, 1e-6)
    assert m == 0.0 and th == 0.0
