"""The laws of one contact combined: ``contact_response``.

It applies the normal, tangential, rolling and twisting laws that the scene's
effects switch on (the others are compiled out), for a grain pair
(:mod:`taichi_dem.forces.pairs`) or a grain and a wall surface
(:mod:`taichi_dem.forces.walls`) alike.
"""
import taichi as ti

from ..laws.normal import normal_force
from ..laws.rolling import bending, rolling_torque_sds, rolling_torque_viscous
from ..laws.tangential import sliding_velocity, tangential_force
from ..laws.twisting import twisting_torque_sds


@ti.func
def contact_response(delta, n, v_ij, spin_i, spin_j, omega_rel, r_star, xi_t, theta_r, theta_tw, c,
                     fx: ti.template()):
    """Loads on grain i from one contact, and the contact's updated history.

    Args:
        delta, n: overlap [m] and unit normal from the partner to grain i.
        v_ij: velocity of grain i minus the partner's (for a wall: its velocity
            at the contact point) [m/s].
        spin_i, spin_j: ``R_i omega_i x n`` and ``R_j omega_j x n`` (zero for a wall) [m/s].
        omega_rel: ``omega_i - omega_j`` [rad/s].
        r_star: the effective radius R* [m].
        xi_t, theta_r, theta_tw: the contact's history (ignored where the effect is off).
        c: the coefficient struct (the grains', or the wall's own material); fx: the
            compile-time Effects.
    Returns:
        force on i [N]; lever ``-(n x F_t)`` [N] (torque on i: ``R_i * lever``,
        on the partner: ``R_j * lever``); rolling plus twisting torque on i [N m]
        (its negative on the partner); xi_t; theta_r; theta_tw.
    """
    v_n = v_ij.dot(n)
    f_n = normal_force(delta, v_n, c.k_n, c.gamma_n, fx.limit_damping)
    f_n_abs = ti.abs(f_n)
    force = f_n * n
    lever = n * 0
    roll = n * 0
    if ti.static(fx.tangential):
        v_t = sliding_velocity(v_ij, v_n, n, spin_i, spin_j)
        f_t, xi_t = tangential_force(xi_t, v_t, n, f_n_abs, c.k_t, c.gamma_t, c.mu, c.dt)
        force += f_t
        lever = -n.cross(f_t)
    # rolling resists the bending part of the relative rotation, twisting its part about n
    if ti.static(fx.rolling_history):
        roll, theta_r = rolling_torque_sds(theta_r, bending(omega_rel, n), n, f_n_abs, r_star,
                                           c.k_r, c.gamma_r, c.mu_r, c.dt)
    elif ti.static(fx.rolling_viscous):
        roll = rolling_torque_viscous(bending(omega_rel, n), c.eta_r)
    if ti.static(fx.twisting_history):
        moment, theta_tw = twisting_torque_sds(theta_tw, omega_rel.dot(n), f_n_abs,
                                               c.k_tw, c.gamma_tw, c.mu_tw, c.dt)
        roll += moment * n
    return force, lever, roll, xi_t, theta_r, theta_tw


@ti.func
def history_value(field: ti.template(), on: ti.template(), i, k, zero):
    """``field[i, k]``, or ``zero`` where the effect (and so the field) is off."""
    value = zero
    if ti.static(on):
        value = field[i, k]
    return value


@ti.func
def store_history(field: ti.template(), on: ti.template(), i, k, value):
    if ti.static(on):
        field[i, k] = value


@ti.func
def store_histories(holder: ti.template(), fx: ti.template(), i, k, xi_t, theta_r, theta_tw):
    """Write a contact's histories into slot ``(i, k)`` of ``holder`` (the contact pool, or the
    wall set's per-surface histories), each only where its effect is on."""
    store_history(holder.xi_t, fx.tangential, i, k, xi_t)
    store_history(holder.theta_r, fx.rolling_history, i, k, theta_r)
    store_history(holder.theta_tw, fx.twisting_history, i, k, theta_tw)
