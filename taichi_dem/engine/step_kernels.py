"""The time step: loads, then symplectic Euler, as kernels that run many steps per launch.

One step has two phases over the grains:

1. ``grain_loads(i)``: grain i's pairs (i, j > i), each evaluated once and
   stored in its slot, plus the walls' loads on i;
2. ``gather_and_update(i)``: the partners' side of i's pairs read back from
   their slots, new velocities from the loads, new positions from the new
   velocities; then the flags: a grain moved ``skin / 2`` since the lists were
   built (rebuild), or a non-finite state (the lowest such grain is kept).

Two drivers run the phases, with the same arithmetic per grain (so the same
bits):

* :func:`advance_workers` (CPU): one launch runs up to ``max_steps`` steps
  with a team of workers (:mod:`taichi_dem.core.workers`), until a step asks for a
  rebuild. A team of two or more rebuilds the lists together (each its share of every
  loop of the rebuild, meeting after each) in the first of the kernel's two top-level
  loops, before the steps, when the launch is asked to (``rebuild_first``): the host
  launches again at once after a step that asked. One worker leaves the rebuild to the
  host. A launch stops after a step with a non-finite state, or after a rebuild whose
  lists no longer fit the pool (the host grows it);
* :func:`advance_queued` and :func:`rebuild_queued` (GPU, Vulkan, Metal): the
  host queues step launches (two parallel loops each) with a rebuild launch
  after every few of them, up to ``GPU_QUEUE`` steps, and reads the flags back
  once per queue (:func:`queue_result`): no host-device sync per step. A step
  runs only while no flag is up, so after the step that asks for a rebuild the
  queued steps are no-ops until the next rebuild launch, which rebuilds on the
  device and lowers the flag: the rebuild comes right after the step that asked,
  as on the CPU. A non-finite state, or lists that no longer fit the pool, keep
  their flag up, so the host sees the state of the step that raised it.

The queue returns ``steps_done * 4 + flags`` (``REBUILD = 1``: lists that no longer fit
the pool, ``NONFINITE = 2``) and the rebuilds it ran; the workers return ``steps_done * 8 +
flags``, where ``ASKED = 4`` (a team: a step asked for a rebuild, which the next launch does
first), REBUILD is also one worker's ask, and -1 means the workers' barrier gave up. A team's
launch that began with a rebuild and has no REBUILD flag rebuilt once (the host counts it).
"""
import taichi as ti

from ..contacts.mesh_list import build_mesh_list
from ..forces.mesh_loads import mesh_loads, moved_off_mesh_lists
from ..forces.pair_loads import incoming_loads, own_pair_loads
from ..forces.wall_loads import wall_loads
from .integrator import positions, velocities
from ..core.workers import STRIDE, WHOLE

REBUILD = 1
NONFINITE = 2
ASKED = 4           # advance_workers, a team: a step asked for a rebuild (the host launches again)
SAVING = 1          # advance_workers' rebuild_first: save the lists, then rebuild
FROM_SAVED = 2      # rebuild from the lists in the "previous build" buffers


@ti.func
def wall_turns(sim: ti.template(), step):
    """``(planes, meshes)``: the turning planes' and the mesh walls' ``(cos, sin)`` ``step``
    steps into the launch (``Turning.turns``): once per step on a CPU worker, once per
    grain in the GPU path's parallel loops."""
    dt = sim.coef[0].dt
    return sim._plane_motion.turns(step, dt), sim._meshes.turns(step, dt)


@ti.func
def grain_loads(sim: ti.template(), pool: ti.template(), meshes: ti.template(), i, plane_turns, mesh_turns):
    """Phase 1 for grain i: its own pairs' loads (stored per slot), the walls' and the mesh
    walls' (``meshes``: their contact lists; ``plane_turns``, ``mesh_turns``: the turning
    walls' angles at this step, from :func:`wall_turns`)."""
    c = sim.coef[0]
    force, torque = own_pair_loads(i, sim.state, pool, sim.periodic, c, sim.effects)
    if ti.static(sim._wall_set.n_surfaces > 0):
        f_w, t_w = wall_loads(i, plane_turns, sim.state, sim._wall_set, sim.coef, sim.effects)
        force += f_w
        torque += t_w
    if ti.static(sim._meshes.n > 0):
        f_m, t_m = mesh_loads(i, mesh_turns, sim.state, sim._meshes, meshes.items, sim.coef, sim.effects)
        force += f_m
        torque += t_m
    sim.state.force[i] = force
    sim.state.torque[i] = torque


@ti.func
def gather_and_update(sim: ti.template(), pool: ti.template(), meshes: ti.template(), i, next_mesh_turns):
    """Phase 2 for grain i: the partners' loads, symplectic Euler, the flags
    (``next_mesh_turns``: the mesh walls' angles at the next step, from :func:`wall_turns`)."""
    state = sim.state
    c = sim.coef[0]
    f_in, t_in = incoming_loads(i, state, pool)
    force = state.force[i] + f_in
    torque = state.torque[i] + t_in
    state.force[i] = force
    state.torque[i] = torque
    # velocities from the loads, then positions from the new velocities
    v, w = velocities(state.velocity[i], state.angular_velocity[i], force, torque, state.inv_mass[i],
                      state.inv_inertia[i], c, sim.effects.has_gravity)
    r, angle = positions(state.position[i], state.angle[i], v, w, c.dt)
    r = sim.periodic.wrap(r)
    state.velocity[i] = v
    state.angular_velocity[i] = w
    state.position[i] = r
    state.angle[i] = angle
    # flags: moved skin/2 since the lists were built; a non-finite state
    moved = sim.periodic.min_image(r - state.position_at_build[i])
    if moved.norm_sqr() > c.half_skin_sq:
        sim._rebuild_flag[None] = 1
    if ti.static(sim._meshes.n > 0):
        # relative to a mesh, a grain may move a whole skin (the mesh is no moving grain)
        if moved_off_mesh_lists(i, r, next_mesh_turns, state, sim._meshes, meshes.items, 4 * c.half_skin_sq):
            sim._rebuild_flag[None] = 1
    check = r.sum() + v.sum() + w.sum()
    if ti.math.isnan(check) or ti.math.isinf(check):
        ti.atomic_min(sim._bad_grain[None], i)


@ti.func
def _flags(sim: ti.template()):
    code = 1 if sim._rebuild_flag[None] != 0 else 0     # 1: a rebuild is asked for; 2 (GPU): lists cut
    if sim._bad_grain[None] < sim.state.n:
        code |= NONFINITE
    return code


@ti.func
def lists_fit(sim: ti.template(), grid: ti.template(), pool: ti.template(), meshes: ti.template()):
    """1 if the lists just rebuilt fit: the pool's rows and slots, and each mesh list; else 0."""
    fits = 1 if grid.max_needed[None] <= pool.capacity and pool.used[None] <= pool.slots else 0
    for m in ti.static(range(sim._meshes.n)):
        if meshes.items[m].max_needed[None] > meshes.items[m].capacity:
            fits = 0
    return fits


@ti.func
def rebuild_in_launch(sim: ti.template(), grid: ti.template(), pool: ti.template(), meshes: ti.template(),
                      w, step, save_old):
    """Every worker's share of a rebuild of the pair and mesh lists, ``step`` steps into the
    launch, saving the lists first if ``save_old`` (else from the lists the host put in the
    "previous build" buffers); 1 if the lists fit (the rebuild flag is then lowered), 0 if the
    pool or a mesh list must grow (the host does that from the saved lists)."""
    team = sim._team
    if w == 0:
        grid.go[None] = 1
        grid.max_needed[None] = 0
        for m in ti.static(range(sim._meshes.n)):
            meshes.items[m].max_needed[None] = 0
    team.sync(w)
    grid.build_lists(sim.state, pool, pool, save_old, team, w)
    for m in ti.static(range(sim._meshes.n)):
        lst = meshes.items[m]
        build_mesh_list(m, sim.state, sim._meshes, lst, lst, save_old, grid.skin[None], step, sim.coef[0].dt,
                        grid.go, team, w)
    fits = lists_fit(sim, grid, pool, meshes)
    # read by every worker before the next write: the flag is next raised after the
    # next step's first barrier, the counts at the next rebuild
    if fits == 1 and w == 0:
        sim._rebuild_flag[None] = 0
    return fits


@ti.kernel
def advance_workers(sim: ti.template(), grid: ti.template(), pool: ti.template(), meshes: ti.template(),
                    max_steps: ti.i32, rebuild_first: ti.i32) -> ti.i32:
    """Up to ``max_steps`` steps on the CPU; stops after a step that asks for a rebuild, or
    raised a non-finite flag. ``rebuild_first`` (a team only): rebuild the lists before the
    first step (and with ``max_steps = 0``, only that): :data:`SAVING` the lists first, or
    :data:`FROM_SAVED` lists the host put in the "previous build" buffers (a resumed or
    re-sorted run); lists that no longer fit take no step. Returns ``steps * 8 + flags``."""
    team = sim._team
    team.start()
    if ti.static(team.workers > 1):
        # the rebuild, in a top-level loop of its own: inlined into the steps' loop, it made
        # the step kernel slower to compile than the two loops apart
        for t in range(team.workers * STRIDE):
            if t % STRIDE == 0:
                w = t // STRIDE
                if rebuild_first != 0:
                    save_old = 1 if rebuild_first == SAVING else 0
                    if rebuild_in_launch(sim, grid, pool, meshes, w, 0, save_old) == 0:
                        if w == 0:
                            sim._rebuild_flag[None] = 2     # the lists were cut: the host grows the pool
    for t in range(team.workers * STRIDE):
        if t % STRIDE == 0:
            w = t // STRIDE
            lo, hi = team.span(w, sim.state.n)
            done = 0
            # read by every worker before its first barrier here; written after it
            running = 1 if sim._rebuild_flag[None] == 0 and max_steps > 0 else 0
            while running:
                plane_turns, mesh_turns = wall_turns(sim, done)
                _, next_mesh_turns = wall_turns(sim, done + 1)
                for i in range(lo, hi):
                    grain_loads(sim, pool, meshes, i, plane_turns, mesh_turns)
                team.sync(w)
                for i in range(lo, hi):
                    gather_and_update(sim, pool, meshes, i, next_mesh_turns)
                team.sync(w)
                done += 1
                # every worker reads the same flags: they were set before the barrier and
                # are next written after the following one
                if _flags(sim) != 0 or team.failed[None] != 0 or done >= max_steps:
                    running = 0
            if t == 0:
                sim._steps_done[None] = done
    flag = sim._rebuild_flag[None]
    code = 0
    if flag == 2:
        code = REBUILD
    elif flag == 1:
        code = ASKED if ti.static(team.workers > 1) else REBUILD
    if sim._bad_grain[None] < sim.state.n:
        code |= NONFINITE
    result = sim._steps_done[None] * 8 + code
    if team.failed[None] != 0:
        result = -1
    sim._rebuild_flag[None] = 0
    _moved_on(sim, sim._steps_done[None])
    return result


@ti.func
def _moved_on(sim: ti.template(), steps):
    """The turning walls' count of steps to the launch start, moved on by the launch's steps."""
    sim._meshes.launch_moved_on(steps)
    sim._plane_motion.launch_moved_on(steps)


GPU_QUEUE = 4096          # most steps queued between two read-backs (the counts fit 14 bits)
GPU_CHECK_MAX = 64        # most steps queued between two rebuild launches


@ti.kernel
def clear_flags(sim: ti.template()):
    """The step flags and the workers' barrier counters cleared (in one kernel: a host write
    of each 0-d field would compile one per field)."""
    sim._bad_grain[None] = sim.state.n
    sim._rebuild_flag[None] = 0
    sim._steps_done[None] = 0
    sim._team.clear()


@ti.kernel
def queue_start(sim: ti.template()):
    """Clear the flags before a queue (a host write since the last may have touched them)."""
    sim._rebuild_flag[None] = 0
    sim._bad_grain[None] = sim.state.n
    sim._steps_done[None] = 0
    sim._device_rebuilds[None] = 0


@ti.kernel
def advance_queued(sim: ti.template(), pool: ti.template(), meshes: ti.template()):
    """One step unless a flag is up (GPU); a no-op after a flagged step until the next
    :func:`rebuild_queued` clears it. No read-back."""
    for i in range(sim.state.n):
        # the flags cannot change during this loop: whether the step runs is decided here,
        # once, so a flag raised during the next loop cannot stop half of its grains
        runs = _flags(sim) == 0
        if i == 0:
            sim._active[None] = 1 if runs else 0
        if runs:
            plane_turns, mesh_turns = wall_turns(sim, sim._steps_done[None])
            grain_loads(sim, pool, meshes, i, plane_turns, mesh_turns)
    for i in range(sim.state.n):
        if sim._active[None] == 1:
            _, next_mesh_turns = wall_turns(sim, sim._steps_done[None] + 1)
            gather_and_update(sim, pool, meshes, i, next_mesh_turns)
    # counted after the loop that reads it (the meshes' angles follow the count)
    if sim._active[None] == 1:
        sim._steps_done[None] += 1


@ti.kernel
def rebuild_queued(sim: ti.template(), grid: ti.template(), pool: ti.template(), meshes: ti.template()):
    """Rebuild the lists if a queued step asked for it (the steps since were no-ops). When
    the lists no longer fit the pool, the rebuild flag stays up (the later steps are no-ops),
    no later launch of the queue rebuilds again (that would save the cut lists over the
    saved ones), and the host grows the pool from the lists saved here
    (NeighbourList.rebuild(save_old=False))."""
    grid.go[None] = 1 if sim._rebuild_flag[None] == 1 and sim._bad_grain[None] >= sim.state.n else 0
    grid.max_needed[None] = 0
    grid.build_lists(sim.state, pool, pool, True, WHOLE, 0)
    for w in ti.static(range(sim._meshes.n)):
        lst = meshes.items[w]
        lst.max_needed[None] = 0
        build_mesh_list(w, sim.state, sim._meshes, lst, lst, True, grid.skin[None], sim._steps_done[None],
                        sim.coef[0].dt, grid.go, WHOLE, 0)
    if grid.go[None] == 1:
        if lists_fit(sim, grid, pool, meshes) == 1:
            sim._rebuild_flag[None] = 0
            sim._device_rebuilds[None] += 1
        else:
            sim._rebuild_flag[None] = 2          # the lists were cut: the host grows the pool


@ti.kernel
def queue_result(sim: ti.template()) -> ti.i32:
    """``flags + 4 * steps done + 65536 * rebuilds done`` of the queue (the one read-back)."""
    _moved_on(sim, sim._steps_done[None])
    return _flags(sim) + 4 * sim._steps_done[None] + 65536 * sim._device_rebuilds[None]
