"""Mesh-wall loads: the listed features of every mesh wall on grain i (``mesh_loads``),
and the rebuild test of the mesh lists (``moved_off_mesh_lists``)."""
import taichi as ti

from ..walls.plane_and_drum import rigid_velocity
from .wall_loads import wall_contact


@ti.func
def mesh_loads(i, mesh_turns, state: ti.template(), meshes: ti.template(), lists: ti.template(),
               coef: ti.template(), fx: ti.template()):
    """Force and torque on grain i from every mesh (``mesh_turns``: their ``(cos, sin)`` at
    this step, ``Turning.turns``); each listed feature where the grain touches is one contact
    with its own history."""
    zero = ti.Vector.zero(state.real, 3)
    force = zero
    torque = zero
    r_i = state.position[i]
    radius_i = state.radius[i]
    for w in ti.static(range(meshes.n)):
        lst = lists[w]
        mesh = meshes.meshes[w]
        c = coef[ti.static(meshes.rows[w])]
        cos_t, sin_t = mesh_turns[w, 0], mesh_turns[w, 1]
        centre = meshes.to_mesh(w, r_i, cos_t, sin_t)
        omega = meshes.omega[w]
        axis = meshes.axis[w]
        # a listed feature was ``gap`` from the centre at the list's build, and the distance to
        # it changes no faster than the centre moves: one with gap - moved > radius cannot
        # touch, and is not tested (most listed features do not touch: 46 of 625 in a small
        # drum). The margin is the rounding's, so a slot tested or not says the same.
        moved = (centre - lst.at_build[i]).norm()
        eps = ti.static(1.2e-7 if state.real == ti.f32 else 2.3e-16)
        beyond = radius_i + moved + 16 * eps * (centre.norm() + radius_i)
        # contacts that end at this step hand their springs on before any load is computed,
        # so that the contact taking them over (a grain crossing onto the next face) loads
        # with them at this same step, as on one smooth surface: each slot is tested once,
        # kept for the hand-over (which runs only when a slot that holds springs, one that
        # touched at the last step, no longer touches) and for the loads
        if ti.static(lst.has_history):
            ended = False
            for k in range(lst.count[i]):
                delta, n_mesh = _no_contact(state.real)
                if lst.gap[i, k] < beyond:
                    delta, n_mesh = mesh.feature_contact(lst.feature[i, k], centre, radius_i)
                lst.touch_now[i, k] = ti.Vector([n_mesh[0], n_mesh[1], n_mesh[2], delta])
                if delta <= 0:                 # (a branch: the histories are read only here)
                    if _held(lst, i, k):
                        ended = True
            if ended:
                hand_over_histories(i, centre, mesh, lst)
        for k in range(lst.count[i]):
            delta = ti.cast(0, state.real)
            n_mesh = zero
            if ti.static(lst.has_history):
                now = lst.touch_now[i, k]
                delta, n_mesh = now[3], ti.Vector([now[0], now[1], now[2]])
            else:
                if lst.gap[i, k] < beyond:
                    delta, n_mesh = mesh.feature_contact(lst.feature[i, k], centre, radius_i)
            if delta > 0:
                n = meshes.to_world(w, n_mesh, cos_t, sin_t)
                v_wall = rigid_velocity(omega, axis, meshes.center[w], r_i - radius_i * n)
                f, t = wall_contact(i, k, delta, n, v_wall, omega * axis, state, lst, c, fx)
                force += f
                torque += t
    return force, torque


@ti.func
def _no_contact(real: ti.template()):
    """``(delta, n)`` of a feature that does not touch, as ``MeshGeometry.feature_contact`` gives it."""
    return ti.cast(-1, real), ti.Vector([0, 0, 1], dt=real)


@ti.func
def _held(lst: ti.template(), i, k):
    """True when slot (i, k) holds a history (it touched at the last step)."""
    held = False
    for name in ti.static(lst.kept):
        value = ti.static(getattr(lst, name))[i, k]
        if ti.static(name == "theta_tw"):
            held = held or value != 0
        else:
            held = held or value.norm_sqr() > 0
    return held


@ti.func
def hand_over_histories(i, centre, mesh: ti.template(), lst: ti.template()):
    """Before the step's contacts: each contact that ended (it holds springs, and its feature
    no longer touches: ``lst.touch_now``) hands its springs over to the touching contact whose
    normal is nearest its own, within 45 degrees (added to that one's, which then loads with
    them at this step), and is cleared: a grain rolling or resting across from one face to the
    next keeps its friction and rolling springs, as on one smooth surface, instead of slipping
    until new ones build."""
    for k in range(lst.count[i]):
        if lst.touch_now[i, k][3] <= 0 and _held(lst, i, k):
            n_end = mesh.feature_normal(lst.feature[i, k], centre)
            best = -1
            best_cos = ti.cast(0.7071, lst.real)
            for j in range(lst.count[i]):
                t_j = lst.touch_now[i, j]
                cos_j = ti.Vector([t_j[0], t_j[1], t_j[2]]).dot(n_end)
                if j != k and t_j[3] > 0 and cos_j > best_cos:
                    best = j
                    best_cos = cos_j
            for name in ti.static(lst.kept):
                field = ti.static(getattr(lst, name))
                if best >= 0:
                    field[i, best] += field[i, k]
                field[i, k] *= 0


@ti.func
def moved_off_mesh_lists(i, r, mesh_turns, state: ti.template(), meshes: ti.template(),
                         lists: ti.template(), skin_sq):
    """True when grain i, now at ``r``, has moved ``skin`` or more in a mesh's frame since
    that mesh's list was built (``mesh_turns``: the meshes' ``(cos, sin)`` at the next step)."""
    moved = False
    for w in ti.static(range(meshes.n)):
        cos_t, sin_t = mesh_turns[w, 0], mesh_turns[w, 1]
        if (meshes.to_mesh(w, r, cos_t, sin_t) - lists[w].at_build[i]).norm_sqr() > skin_sq:
            moved = True
    return moved
