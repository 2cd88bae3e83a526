"""Mesh-wall loads: the listed features of every mesh wall on grain i (``mesh_loads``),
and the rebuild test of the mesh lists (``moved_off_mesh_lists``)."""
import taichi as ti

from ..walls import rigid_velocity
from .walls import _wall_contact


@ti.func
def mesh_loads(i, step, state: ti.template(), meshes: ti.template(), lists: ti.template(),
               coef: ti.template(), fx: ti.template()):
    """Force and torque on grain i from every mesh, ``step`` steps into the launch; each
    listed feature where the grain touches is one contact with its own history."""
    zero = ti.Vector.zero(state.real, 3)
    force = zero
    torque = zero
    r_i = state.position[i]
    radius_i = state.radius[i]
    dt = coef[0].dt
    for w in ti.static(range(meshes.n)):
        lst = lists[w]
        mesh = meshes.meshes[w]
        c = coef[ti.static(meshes.rows[w])]
        cos_t, sin_t = meshes.turn(w, step, dt)
        centre = meshes.to_mesh(w, r_i, cos_t, sin_t)
        omega = meshes.motion[w].omega
        axis = meshes.motion[w].axis
        for k in range(lst.count[i]):
            delta, n_mesh = mesh.feature_contact(lst.feature[i, k], centre, radius_i)
            n = meshes.to_world(w, n_mesh, cos_t, sin_t)
            v_wall = rigid_velocity(omega, axis, meshes.motion[w].center, r_i - radius_i * n)
            f, t = _wall_contact(i, k, delta, n, v_wall, omega * axis, state, lst, c, fx)
            force += f
            torque += t
    return force, torque


@ti.func
def moved_off_mesh_lists(i, r, step, state: ti.template(), meshes: ti.template(), lists: ti.template(),
                         skin_sq, dt):
    """True when grain i, now at ``r``, has moved ``skin`` or more in a mesh's frame since
    that mesh's list was built (``step``: steps into the launch of the next step)."""
    moved = False
    for w in ti.static(range(meshes.n)):
        cos_t, sin_t = meshes.turn(w, step, dt)
        if (meshes.to_mesh(w, r, cos_t, sin_t) - lists[w].at_build[i]).norm_sqr() > skin_sq:
            moved = True
    return moved
