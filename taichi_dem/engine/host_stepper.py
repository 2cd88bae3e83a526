"""The host side of a step: launches, read-backs, and what follows them.

``step(sim, n)`` runs ``n`` steps: on the CPU, launches of the worker kernel
(``step_kernels.advance_workers``), each running steps until a non-finite state is
flagged or a step asks for a rebuild (a team of two or more workers rebuilds at the
start of the next launch, unless the lists outgrow the pool; one worker leaves every
rebuild to the host); on a GPU, queues of step and rebuild launches
with one read-back (``advance_queued``). Between launches it counts the steps and rebuilds done,
writes the turning walls' motion for the next launch, re-sorts the grains every
``sort_every`` steps, grows the neighbour lists, and stops the run with
:class:`NonFiniteStateError` naming the first bad grain.
"""
import weakref

import numpy as np

from . import step_kernels

MAX_STEPS_PER_LAUNCH = 1 << 20   # CPU: steps one worker launch may run (its count must fit the i32 result;
                                 # the barrier count bounds it too: WorkerTeam.max_steps_per_launch)


class NonFiniteStateError(FloatingPointError):
    """The state went non-finite; the message names the step, the grain and the quantity."""


def step(sim, n: int):
    """Advance ``sim`` by ``n`` time steps."""
    sim.build()
    remaining = n
    while remaining > 0:
        batch = min(remaining, MAX_STEPS_PER_LAUNCH, sim._team.max_steps_per_launch(sim._meshes.n))
        if sim._resort_every:  # stop at the next multiple of sort_every, whatever the rebuilds
            batch = min(batch, sim._resort_every - sim.steps % sim._resort_every)
        if sim._on_cpu:
            code = advance_workers(sim, batch)
        else:
            code = advance_queued(sim, batch)
        done = code >> 2
        sim.steps += done
        remaining -= done
        if code & step_kernels.NONFINITE:
            raise_nonfinite(sim)
        sort_due = sim._resort_every and sim.steps % sim._resort_every == 0
        if code & step_kernels.REBUILD:
            # one CPU worker: a rebuild is asked for (a re-sort does one anyway); a team or a
            # GPU: the lists were rebuilt on the device but did not fit, so grow the pool from
            # the lists saved before that rebuild, before a re-sort reads them
            asked = sim._on_cpu and sim._team.workers == 1
            if not (asked and sort_due):
                sim.contacts.rebuild(save_old=asked, in_launch=False)
        if sort_due:
            sim._sort()


def advance_workers(sim, batch: int, rebuild_first: int = 0) -> int:
    """Launches of the CPU workers: up to ``batch`` steps, after a rebuild of the lists if
    ``rebuild_first`` (``step_kernels.SAVING`` / ``FROM_SAVED``); steps done * 4 + flags.
    After a step that asked a team for a rebuild, the next launch rebuilds first (saving the
    lists) and steps on, so a team's rebuild comes right after the step that asked, as one
    worker's comes from the host."""
    done = 0
    while True:
        code = step_kernels.advance_workers(sim, sim.contacts.grid, sim.pool, sim.contacts.mesh_lists,
                                            batch - done, rebuild_first)
        if code < 0:
            raise RuntimeError("the CPU workers' barrier gave up (a worker had no thread); "
                               "set TAICHI_DEM_CPU_WORKERS=0 to step on one thread")
        if rebuild_first and sim._team.workers > 1 and not code & step_kernels.REBUILD:
            sim.contacts.rebuilds += 1      # the rebuild the launch began with fit (no read-back)
        done += code >> 3
        if code & 7 != step_kernels.ASKED:
            return done * 4 + (code & 3)
        rebuild_first = step_kernels.SAVING


def launch_rebuild_of(sim):
    """``NeighbourList.launch_rebuild`` for ``sim``'s CPU team: a launch of the step kernel that
    only rebuilds (the first lists, a re-sort's, a resumed run's); True if the lists fit."""
    ref = weakref.ref(sim)

    def rebuild(save_old: bool) -> bool:
        mode = step_kernels.SAVING if save_old else step_kernels.FROM_SAVED
        return not advance_workers(ref(), 0, mode) & step_kernels.REBUILD
    return rebuild


def advance_queued(sim, batch: int) -> int:
    """Up to ``batch`` steps queued on the GPU, a rebuild launch after every
    ``sim._check_every`` of them and at the end; one read-back."""
    step_kernels.queue_start(sim)
    grid, pool = sim.contacts.grid, sim.pool
    queued = min(batch, step_kernels.GPU_QUEUE)
    while queued > 0:
        for _ in range(min(sim._check_every, queued)):
            step_kernels.advance_queued(sim, pool, sim.contacts.mesh_lists)
        queued -= sim._check_every
        step_kernels.rebuild_queued(sim, grid, pool, sim.contacts.mesh_lists)
    code = step_kernels.queue_result(sim)
    done, rebuilds = (code >> 2) & 0x3FFF, code >> 16
    sim.contacts.rebuilds += rebuilds
    # steps skipped after a rebuild is asked for: about half the check interval, so keep
    # it near an eighth of the steps between rebuilds
    sim._check_every = max(1, min(step_kernels.GPU_CHECK_MAX, done // (8 * rebuilds) if rebuilds
                                  else 2 * sim._check_every))
    return code & 0xFFFF


def raise_nonfinite(sim):
    """Raise :class:`NonFiniteStateError` for the first grain the step flagged."""
    i = int(sim._ids[int(sim._bad_grain[None])])
    snap = sim.snapshot()
    bad = [q for q in ("position", "velocity", "angular_velocity", "force", "torque")
           if not np.all(np.isfinite(snap[q][i]))]
    raise NonFiniteStateError(
        f"non-finite state at step {sim.steps} (t = {sim.time:.6g} s): grain {i} has "
        f"non-finite {', '.join(bad) or 'state'} (position {snap['position'][i].tolist()}); "
        f"check dt against the stability bound and the initial overlaps")
