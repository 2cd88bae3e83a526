"""The contact response: the laws of one contact combined, and the per-grain loops.

``contact_response`` applies the normal, tangential, rolling and twisting laws
that the scene's effects switch on (the others are compiled out). Each step then runs:

* ``own_pair_loads(i)``: evaluate grain i's pairs (i, j > i) once each, store
  each pair's loads in its slot, and return their sum on i;
* ``wall_loads(i)``: the loads of every wall surface on grain i;
* ``incoming_loads(j)``: the loads on grain j of the pairs (i < j, j), read
  back from their slots with the opposite sign (Newton's third law exactly).
"""
import taichi as ti

from ..laws.normal import normal_force
from ..laws.rolling import bending, rolling_torque_sds, rolling_torque_viscous
from ..laws.tangential import sliding_velocity, tangential_force
from ..laws.twisting import twisting_torque_sds
from ..walls import plane_overlap, rigid_velocity, shell_overlap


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
def _history(field: ti.template(), on: ti.template(), i, k, zero):
    """``field[i, k]``, or ``zero`` where the effect (and so the field) is off."""
    value = zero
    if ti.static(on):
        value = field[i, k]
    return value


@ti.func
def _store(field: ti.template(), on: ti.template(), i, k, value):
    if ti.static(on):
        field[i, k] = value


@ti.func
def own_pair_loads(i, state: ti.template(), pool: ti.template(), periodic: ti.template(),
                   c, fx: ti.template()):
    """Evaluate grain i's pairs (i, j > i), store their loads, return the force and torque on i."""
    zero = ti.Vector.zero(state.real, 3)
    none = ti.cast(0, state.real)
    r_i = state.position[i]
    v_i = state.velocity[i]
    w_i = state.angular_velocity[i]
    radius_i = state.radius[i]
    force = zero
    torque = zero
    for k in range(pool.count[i]):
        j = pool.partner[i, k]
        d = periodic.min_image(r_i - state.position[j])
        radius_j = state.radius[j]
        reach = radius_i + radius_j
        dist2 = d.norm_sqr()
        if dist2 < reach * reach:
            # touching: normal from j to i (coincident centres: +z, since i < j)
            dist = ti.sqrt(dist2)
            n = ti.Vector([0, 0, 1], dt=state.real)
            if dist > 0:
                n = d * (1 / dist)
            w_j = state.angular_velocity[j]
            f, lever, roll, xi, th, tw = contact_response(
                reach - dist, n, v_i - state.velocity[j], radius_i * w_i.cross(n),
                radius_j * w_j.cross(n), w_i - w_j, radius_i * radius_j / reach,
                _history(pool.xi_t, fx.tangential, i, k, zero),
                _history(pool.theta_r, fx.rolling_history, i, k, zero),
                _history(pool.theta_tw, fx.twisting_history, i, k, none), c, fx)
            _store(pool.xi_t, fx.tangential, i, k, xi)
            _store(pool.theta_r, fx.rolling_history, i, k, th)
            _store(pool.theta_tw, fx.twisting_history, i, k, tw)
            pool.touching[i, k] = 1
            pool.pair_force[i, k] = f
            if ti.static(pool.has_torque):
                pool.partner_torque[i, k] = radius_j * lever - roll
            force += f
            torque += radius_i * lever + roll
        elif pool.touching[i, k]:
            # the grains have parted: the contact has ended, drop its history
            pool.touching[i, k] = 0
            _store(pool.xi_t, fx.tangential, i, k, zero)
            _store(pool.theta_r, fx.rolling_history, i, k, zero)
            _store(pool.theta_tw, fx.twisting_history, i, k, none)
    return force, torque


@ti.func
def incoming_loads(j, state: ti.template(), pool: ti.template()):
    """Force and torque on grain j from the pairs (i < j, j), read from their slots."""
    zero = ti.Vector.zero(state.real, 3)
    force = zero
    torque = zero
    for s in range(pool.in_count[j]):
        slot = pool.incoming[j, s]
        i = slot // pool.capacity
        k = slot - i * pool.capacity
        if pool.touching[i, k]:
            force -= pool.pair_force[i, k]
            if ti.static(pool.has_torque):
                torque += pool.partner_torque[i, k]
    return force, torque


@ti.func
def _wall_contact(i, slot, delta, n, v_wall, omega_wall, state: ti.template(), walls: ti.template(),
                  c, fx: ti.template()):
    """Loads on grain i from one wall surface (slot), updating that surface's history."""
    zero = ti.Vector.zero(state.real, 3)
    none = ti.cast(0, state.real)
    force = zero
    torque = zero
    if delta > 0:
        w_i = state.angular_velocity[i]
        radius_i = state.radius[i]
        f, lever, roll, xi, th, tw = contact_response(
            delta, n, state.velocity[i] - v_wall, radius_i * w_i.cross(n), zero,
            w_i - omega_wall, radius_i,
            _history(walls.xi_t, fx.tangential, i, slot, zero),
            _history(walls.theta_r, fx.rolling_history, i, slot, zero),
            _history(walls.theta_tw, fx.twisting_history, i, slot, none), c, fx)
        _store(walls.xi_t, fx.tangential, i, slot, xi)
        _store(walls.theta_r, fx.rolling_history, i, slot, th)
        _store(walls.theta_tw, fx.twisting_history, i, slot, tw)
        force = f
        torque = radius_i * lever + roll
    else:
        _store(walls.xi_t, fx.tangential, i, slot, zero)
        _store(walls.theta_r, fx.rolling_history, i, slot, zero)
        _store(walls.theta_tw, fx.twisting_history, i, slot, none)
    return force, torque


@ti.func
def wall_loads(i, state: ti.template(), walls: ti.template(), coef: ti.template(), fx: ti.template()):
    """Force and torque on grain i from every wall surface of the scene; each wall's
    contacts use its row of the coefficient field ``coef`` (row 0: the grains')."""
    zero = ti.Vector.zero(state.real, 3)
    force = zero
    torque = zero
    r_i = state.position[i]
    radius_i = state.radius[i]
    for w in ti.static(range(walls.n_planes)):
        normal = walls.plane[w].normal
        c = coef[ti.static(walls.plane_row[w])]
        f, t = _wall_contact(i, w, plane_overlap(walls.plane[w].point, normal, r_i, radius_i),
                             normal, zero, zero, state, walls, c, fx)
        force += f
        torque += t
    for d in ti.static(range(walls.n_drums)):
        center = walls.drum[d].center
        axis = walls.drum[d].axis
        omega = walls.drum[d].omega
        slot = ti.static(walls.drum_slot[d])
        c = coef[ti.static(walls.drum_row[d])]
        # cylindrical shell
        delta, n = shell_overlap(center, axis, walls.drum[d].radius, r_i, radius_i)
        v_wall = rigid_velocity(omega, axis, center, r_i - radius_i * n)
        f, t = _wall_contact(i, slot, delta, n, v_wall, omega * axis, state, walls, c, fx)
        force += f
        torque += t
        if ti.static(walls.drum_end_walls[d]):
            z = (r_i - center).dot(axis)
            half = walls.drum[d].half_length
            for side in ti.static(range(2)):
                sign = ti.static(1 - 2 * side)          # +1: the -length/2 wall, normal +axis
                n_end = sign * axis
                delta_end = radius_i - (half + sign * z)
                v_end = rigid_velocity(omega, axis, center, r_i - radius_i * n_end)
                f, t = _wall_contact(i, slot + 1 + side, delta_end, n_end, v_end, omega * axis,
                                     state, walls, coef[ti.static(walls.drum_end_row[d])], fx)
                force += f
                torque += t
    return force, torque
