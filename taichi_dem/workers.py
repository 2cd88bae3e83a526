"""CPU workers that step together: one kernel launch for many time steps.

Taichi's CPU parallel loops hand chunks of 512 iterations to a thread pool
whose threads sleep between loops. Each hand-off costs 80-100 us on a virtual
machine (``taichi-dem bench profile``), twice per step, and a chunk lands on
whichever thread is free, so a thread rarely updates the grains whose loads
it has just computed: their cache lines sit in the other core's cache.

Here a launch starts ``W`` workers, one per thread. Worker ``w`` owns the
contiguous grains ``[w N / W, (w + 1) N / W)`` for the whole launch and runs
the phases of every step on them serially; the workers meet at a spinning
barrier between phases. Each grain's arithmetic is the same whatever ``W``,
so runs are bitwise identical for any number of workers. The grains are kept
in cell order (:mod:`taichi_dem.reorder`), so the owned ranges are slabs of
the scene, like MPI ranks' domains, and little crosses between the cores.

The barrier counts arrivals in one integer: the ``g``-th barrier of a launch
is passed when ``W g`` workers have arrived; each worker counts the barriers it
has passed (:meth:`WorkerTeam.sync`). A launch that cannot give every
worker its own thread would deadlock, so :func:`team_size` first checks that
``W`` workers do meet (once per process) and falls back to one worker.
"""

import os
import warnings

import taichi as ti

STRIDE = 512            # Taichi's CPU chunk: iteration w * STRIDE is the first of chunk w
SPIN_LIMIT = 1 << 28    # spins before a barrier gives up (seconds: only a broken launch gets there)
PAD = 16                # i32 entries between two workers' counters (a cache line each)
BARRIERS_PER_REBUILD = 16   # at least those of HashGrid.build_lists (13), plus one per mesh

_checked: dict = {}


@ti.data_oriented
class WorkerTeam:
    """Barrier fields of a team of ``workers`` CPU workers (1: no barrier at all)."""

    def __init__(self, group, workers: int, spin_limit: int = SPIN_LIMIT):
        self.workers = workers
        self.spin_limit = spin_limit
        self.arrived = group.scalar(ti.i32)     # arrivals at barriers in this launch
        self.zero = group.scalar(ti.i32)        # 0, read at run time (an atomic add of a literal 0 is folded away)
        self.failed = group.scalar(ti.i32)      # 1 when a barrier gave up
        self.passed = group.scalar(ti.i32, (workers * PAD,))   # barriers worker w passed, at w * PAD

    def reset(self):
        """Zero the fields (a new field need not be zero off the CPU)."""
        for f in (self.arrived, self.zero, self.failed):
            f[None] = 0
        self.passed.fill(0)

    @ti.func
    def start(self):
        """At the top of a launch, before its workers' loop: no arrivals, no barrier passed."""
        self.arrived[None] = 0
        for w in range(self.workers):
            self.passed[w * PAD] = 0

    @ti.func
    def sync(self, w):
        """Worker ``w`` waits at the next barrier of the launch until every worker is there."""
        if ti.static(self.workers > 1):
            g = self.passed[w * PAD] + 1
            self.passed[w * PAD] = g
            self.barrier(g)

    def max_steps_per_launch(self, n_meshes: int) -> int:
        """Steps a launch may run before the barrier count (an i32 of all arrivals) could wrap:
        two barriers a step, and a rebuild's (at most one a step)."""
        return max(1, (2**31 - 1) // (self.workers * (BARRIERS_PER_REBUILD + 2 + n_meshes)))

    @ti.func
    def span(self, w, n):
        """Grains ``[lo, hi)`` of worker ``w`` of ``n``."""
        return w * n // self.workers, (w + 1) * n // self.workers

    @ti.func
    def barrier(self, generation):
        """Wait until every worker has arrived at barrier number ``generation`` (1, 2, ...)."""
        if ti.static(self.workers > 1):
            zero = self.zero[None]
            ti.atomic_add(self.arrived[None], 1)
            target = self.workers * generation
            spins = 0
            while ti.atomic_add(self.arrived[None], zero) < target and spins < ti.static(self.spin_limit):
                spins += 1
            if spins >= ti.static(self.spin_limit):
                self.failed[None] = 1


@ti.kernel
def _meet(team: ti.template(), rounds: ti.i32) -> ti.i32:
    team.arrived[None] = 0
    team.failed[None] = 0
    for t in range(team.workers * STRIDE):
        if t % STRIDE == 0:
            for g in range(rounds):
                team.barrier(g + 1)
    return team.failed[None]


def team_size(threads: int) -> int:
    """``threads`` if that many workers meet at a barrier on this runtime, else 1."""
    if threads <= 1:
        return 1
    if os.environ.get("TAICHI_DEM_CPU_WORKERS") == "0":
        return 1
    key = (id(ti.lang.impl.get_runtime().prog), threads)
    if key not in _checked:
        from .fields import FieldGroup
        group = FieldGroup()
        team = WorkerTeam(group, threads, spin_limit=1 << 22)
        group.finalize()
        team.reset()
        failed = _meet(team, 100)
        group.destroy()
        if failed:
            warnings.warn(f"{threads} CPU workers did not meet at a barrier (Taichi did not give each its own "
                          "thread): stepping on one thread", RuntimeWarning, stacklevel=2)
        _checked[key] = 1 if failed else threads
    return _checked[key]


@ti.data_oriented
class WholeLoops:
    """The loop plan of a kernel's top-level loops (each over all items, parallel or serial as
    it is configured), for code that also runs inside a team's workers (``span`` / ``sync``
    with ``w = 0``): the rebuild on the host and on a GPU."""

    @ti.func
    def span(self, w, n):
        return 0, n

    @ti.func
    def sync(self, w):
        pass


WHOLE = WholeLoops()
