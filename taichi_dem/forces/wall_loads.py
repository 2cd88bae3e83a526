"""Wall loads: every wall surface of the scene on grain i (``wall_loads``), each surface
with its own contact history and its own row of contact coefficients."""
import taichi as ti

from ..walls.plane_and_drum import plane_overlap, rigid_velocity, shell_overlap
from .contact import contact_response, history_value, store_histories


@ti.func
def wall_contact(i, slot, delta, n, v_wall, omega_wall, state: ti.template(), walls: ti.template(),
                  c, fx: ti.template()):
    """Loads on grain i from one wall surface (slot), updating that surface's history."""
    zero = ti.Vector.zero(state.real, 3)
    none = ti.cast(0, state.real)
    force = zero
    torque = zero
    if delta > 0:
        w_i = state.angular_velocity[i]
        radius_i = state.radius[i]
        at = ti.Vector([i, slot])
        f, lever, roll, xi, th, tw = contact_response(
            delta, n, state.velocity[i] - v_wall, radius_i * w_i.cross(n), zero,
            w_i - omega_wall, radius_i,
            history_value(walls.xi_t, fx.tangential, at, zero),
            history_value(walls.theta_r, fx.rolling_history, at, zero),
            history_value(walls.theta_tw, fx.twisting_history, at, none), c, fx)
        store_histories(walls, fx, at, xi, th, tw)
        force = f
        torque = radius_i * lever + roll
    else:
        store_histories(walls, fx, ti.Vector([i, slot]), zero, zero, none)
    return force, torque


@ti.func
def wall_loads(i, plane_turns, state: ti.template(), walls: ti.template(), coef: ti.template(),
               fx: ti.template()):
    """Force and torque on grain i from every wall surface of the scene (``plane_turns``: the
    turning planes' ``(cos, sin)`` at this step, ``Turning.turns``); each wall's contacts use
    its row of the coefficient field ``coef`` (row 0: the grains')."""
    zero = ti.Vector.zero(state.real, 3)
    force = zero
    torque = zero
    r_i = state.position[i]
    radius_i = state.radius[i]
    for w in ti.static(range(walls.n_planes)):
        point = walls.plane[w].point
        normal = walls.plane[w].normal
        v_wall = zero
        omega_wall = zero
        if ti.static(walls.plane_turn[w] >= 0):
            # a turning plane: its point and normal turned about its axis, its velocity there
            k = ti.static(walls.plane_turn[w])
            turning = walls.turning_planes
            cos_t, sin_t = plane_turns[k, 0], plane_turns[k, 1]
            centre = turning.center[k]
            point = centre + turning.to_world(k, point - centre, cos_t, sin_t)
            normal = turning.to_world(k, normal, cos_t, sin_t)
            omega_wall = turning.omega[k] * turning.axis[k]
            v_wall = omega_wall.cross(r_i - radius_i * normal - centre)
        c = coef[ti.static(walls.plane_row[w])]
        f, t = wall_contact(i, w, plane_overlap(point, normal, r_i, radius_i),
                             normal, v_wall, omega_wall, state, walls, c, fx)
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
        f, t = wall_contact(i, slot, delta, n, v_wall, omega * axis, state, walls, c, fx)
        force += f
        torque += t
        if ti.static(walls.drum_end_walls[d]):
            z = (r_i - center).dot(axis)
            half = walls.drum[d].half_length
            # a run-time loop, not unrolled: both end walls share one copy of the contact law,
            # which the step kernel would otherwise compile twice (sign * z is exact either way)
            for side in range(2):
                sign = ti.cast(1 - 2 * side, state.real)   # +1: the -length/2 wall, normal +axis
                n_end = sign * axis
                delta_end = radius_i - (half + sign * z)
                v_end = rigid_velocity(omega, axis, center, r_i - radius_i * n_end)
                f, t = wall_contact(i, slot + 1 + side, delta_end, n_end, v_end, omega * axis,
                                     state, walls, coef[ti.static(walls.drum_end_row[d])], fx)
                force += f
                torque += t
    return force, torque
