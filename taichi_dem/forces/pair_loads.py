"""Grain-pair loads, per grain, each pair evaluated once.

* ``own_pair_loads(i)``: evaluate grain i's pairs (i, j > i) once each, store
  each pair's loads in its slot (``start[i] + k``), and return their sum on i;
* ``incoming_loads(j)``: the loads on grain j of the pairs (i < j, j), read
  back from their slots with the opposite sign (Newton's third law exactly). A slot
  whose pair does not touch holds zero loads: its pair's evaluation writes them when the
  grains part, and the rebuild when it fills the slot.
"""
import taichi as ti

from .contact import contact_response, history_value, store_histories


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
    base = pool.start[i]
    for k in range(pool.count[i]):
        j = pool.partner[i, k]
        s = base + k
        d = periodic.min_image(r_i - state.position[j])
        radius_j = state.radius[j]
        reach = radius_i + radius_j
        dist2 = d.norm_sqr()
        if dist2 < reach * reach:
            # touching: normal from j to i (coincident centres: +z, since i < j); the
            # histories are turned into the contact plane along d itself (d / |d|^2 comes
            # before the square root), unless 1 / |d|^2 is infinite (isinf tests in Taichi's
            # default float type, f32: |d| below ~5e-20 m)
            dist = ti.sqrt(dist2)
            inv_dist2 = 1 / dist2
            n = ti.Vector([0, 0, 1], dt=state.real)
            along = n
            along_per_d2 = n
            if dist > 0:
                n = d * (1 / dist)
                along = n
                along_per_d2 = n
                if not ti.math.isinf(inv_dist2):
                    along = d
                    along_per_d2 = d * inv_dist2
            w_j = state.angular_velocity[j]
            f, lever, roll, xi, th, tw = contact_response(
                reach - dist, n, along, along_per_d2, v_i - state.velocity[j], radius_i * w_i.cross(n),
                radius_j * w_j.cross(n), w_i - w_j, radius_i * radius_j / reach,
                history_value(pool.xi_t, fx.tangential, s, zero),
                history_value(pool.theta_r, fx.rolling_history, s, zero),
                history_value(pool.theta_tw, fx.twisting_history, s, none), c, fx)
            store_histories(pool, fx, s, xi, th, tw)
            pool.touching[s] = 1
            pool.pair_force[s] = f
            if ti.static(pool.has_torque):
                pool.partner_torque[s] = radius_j * lever - roll
            force += f
            torque += radius_i * lever + roll
        elif pool.touching[s]:
            # the grains have parted: the contact has ended, drop its history and its loads
            pool.touching[s] = 0
            store_histories(pool, fx, s, zero, zero, none)
            pool.pair_force[s] = zero
            if ti.static(pool.has_torque):
                pool.partner_torque[s] = zero
    return force, torque


@ti.func
def incoming_loads(j, state: ti.template(), pool: ti.template()):
    """Force and torque on grain j from the pairs (i < j, j), read from their slots."""
    zero = ti.Vector.zero(state.real, 3)
    force = zero
    torque = zero
    for s in range(pool.in_count[j]):
        # every listed slot, without its touching flag: a slot that does not touch holds
        # exact zeros (the pool's invariant), so it adds nothing, and no branch the CPU
        # cannot predict (a third of the listed pairs touch) and no flag are read
        slot = pool.incoming[j, s]
        force -= pool.pair_force[slot]
        if ti.static(pool.has_torque):
            torque += pool.partner_torque[slot]
    return force, torque
