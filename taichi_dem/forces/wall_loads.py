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
            delta, n, n, n, state.velocity[i] - v_wall, radius_i * w_i.cross(n), zero,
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
    for lo, hi in ti.static(walls.plane_runs):
        if ti.static(hi - lo > 1):
            # static planes lo..hi-1 with one coefficient row: a run-time loop, so that they
            # share one copy of the contact law (the step kernel would compile one per plane)
            for w in range(lo, hi):
                normal = walls.plane[w].normal
                f, t = wall_contact(i, w, plane_overlap(walls.plane[w].point, normal, r_i, radius_i),
                                     normal, zero, zero, state, walls, coef[ti.static(walls.plane_row[lo])], fx)
                force += f
                torque += t
        else:
            w = ti.static(lo)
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
        shell_row = ti.static(walls.drum_row[d])
        end_row = ti.static(walls.drum_end_row[d])
        z = (r_i - center).dot(axis)
        half = walls.drum[d].half_length
        # the shell (0) and the end walls (1, 2) as a run-time loop, not unrolled: they share
        # one copy of the contact law, which the step kernel would otherwise compile three times
        for s in range(ti.static(3 if walls.drum_end_walls[d] else 1)):
            delta = ti.cast(0, state.real)
            n = axis * 0
            row = shell_row
            if s == 0:
                delta, n = shell_overlap(center, axis, walls.drum[d].radius, r_i, radius_i)
            else:
                sign = ti.cast(3 - 2 * s, state.real)      # +1: the -length/2 wall, normal +axis
                n = sign * axis
                delta = radius_i - (half + sign * z)
                row = end_row
            v_wall = rigid_velocity(omega, axis, center, r_i - radius_i * n)
            f, t = wall_contact(i, slot + s, delta, n, v_wall, omega * axis, state, walls, coef[row], fx)
            force += f
            torque += t
    return force, torque
