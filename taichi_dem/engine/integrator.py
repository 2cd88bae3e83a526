"""Symplectic Euler, eqs. (8)-(11): velocities from the loads, then positions from the new
velocities (docs/model.md, section 7). Pure ``ti.func``s of one grain."""
import taichi as ti


@ti.func
def velocities(v, w, force, torque, inv_mass, inv_inertia, c, has_gravity: ti.template()):
    """Eqs. (8)-(9): ``v + dt (F / m + g)`` [m/s] and ``w + dt tau / I`` [rad/s]."""
    v_new = v + c.dt * force * inv_mass
    if ti.static(has_gravity):
        v_new += c.dt * c.gravity
    return v_new, w + c.dt * torque * inv_inertia


@ti.func
def positions(r, angle, v, w, dt):
    """Eqs. (10)-(11), with the new velocities: ``r + dt v`` [m] and ``angle + dt w`` [rad]
    (the caller wraps ``r`` into a periodic box)."""
    return r + dt * v, angle + dt * w
