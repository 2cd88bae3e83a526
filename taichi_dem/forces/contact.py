"""The laws of one contact combined: ``contact_response``.

It applies the law that the scene's effects choose for each slot (normal,
tangential, rolling, twisting; :mod:`taichi_dem.laws.registry`), calling each
law's ``response`` (a ``ti.func`` of the slot's signature) picked at compile
time; a slot that is off is compiled out. The same code serves a grain pair
(:mod:`taichi_dem.forces.pair_loads`) and a grain and a wall surface
(:mod:`taichi_dem.forces.wall_loads`).
"""
import taichi as ti

from ..laws.tangential import turn_into_plane


@ti.func
def contact_response(delta, n, d, d_per_d2, v_ij, spin_i, spin_j, omega_rel, r_star, xi_t, theta_r,
                     theta_tw, c, fx: ti.template()):
    """Loads on grain i from one contact, and the contact's updated history.

    Args:
        delta, n: overlap [m] and unit normal from the partner to grain i.
        d, d_per_d2: a vector along n and ``d / |d|^2``, for turning the histories into the
            contact plane (:func:`~taichi_dem.laws.tangential.turn_into_plane`): a grain pair's
            separation, a wall's ``n`` and ``n``.
        v_ij: velocity of grain i minus the partner's (for a wall: its velocity
            at the contact point) [m/s].
        spin_i, spin_j: ``R_i omega_i x n`` and ``R_j omega_j x n`` (zero for a wall) [m/s].
        omega_rel: ``omega_i - omega_j`` [rad/s].
        r_star: the effective radius R* [m].
        xi_t, theta_r, theta_tw: the contact's history as stored (ignored where the effect
            is off).
        c: the coefficient struct (the grains', or the wall's own material); fx: the
            compile-time Effects.
    Returns:
        force on i [N]; lever ``-(n x F_t)`` [N] (torque on i: ``R_i * lever``,
        on the partner: ``R_j * lever``); rolling plus twisting torque on i [N m]
        (its negative on the partner); xi_t; theta_r; theta_tw.
    """
    v_n = v_ij.dot(n)
    f_n = ti.static(fx.law("normal").response)(delta, v_n, r_star, c, fx.limit_damping)
    f_n_abs = ti.abs(f_n)
    force = f_n * n
    lever = n * 0
    roll = n * 0
    if ti.static(fx.on("tangential")):
        xi_t = turn_into_plane(xi_t, d, d_per_d2)
        f_t, xi_t = ti.static(fx.law("tangential").response)(xi_t, v_ij, v_n, n, spin_i, spin_j, f_n_abs, c)
        force += f_t
        lever = -n.cross(f_t)
    # rolling resists the bending part of the relative rotation, twisting its part about n
    if ti.static(fx.on("rolling")):
        if ti.static(fx.rolling_history):
            theta_r = turn_into_plane(theta_r, d, d_per_d2)
        roll, theta_r = ti.static(fx.law("rolling").response)(theta_r, omega_rel, n, f_n_abs, r_star, c)
    if ti.static(fx.on("twisting")):
        moment, theta_tw = ti.static(fx.law("twisting").response)(theta_tw, omega_rel, n, f_n_abs, c)
        roll += moment * n
    return force, lever, roll, xi_t, theta_r, theta_tw


@ti.func
def history_value(field: ti.template(), on: ti.template(), index, zero):
    """``field[index]``, or ``zero`` where the effect (and so the field) is off."""
    value = zero
    if ti.static(on):
        value = field[index]
    return value


@ti.func
def store_history(field: ti.template(), on: ti.template(), index, value):
    if ti.static(on):
        field[index] = value


@ti.func
def store_histories(holder: ti.template(), fx: ti.template(), index, xi_t, theta_r, theta_tw):
    """Write a contact's histories at ``index`` of ``holder`` (a slot of the contact pool, or
    ``(grain, surface)`` of the wall set's histories), each only where its effect is on."""
    store_history(holder.xi_t, fx.tangential, index, xi_t)
    store_history(holder.theta_r, fx.rolling_history, index, theta_r)
    store_history(holder.theta_tw, fx.twisting_history, index, theta_tw)
