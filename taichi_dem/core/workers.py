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
in cell order (:mod:`taichi_dem.contacts.grain_order`), so the owned ranges are slabs of
the scene, like MPI ranks' domains, and little crosses between the cores.

The barrier counts arrivals in one integer: the ``g``-th barrier of a launch
is passed when ``W g`` workers have arrived; each worker counts the barriers it
has passed (:meth:`WorkerTeam.sync`). A launch that cannot give every
worker its own thread would deadlock, so :func:`team_size` first checks that
``W`` workers do meet (once per process) and falls back to one worker.

A waiting worker spins: with a CPU each, a meeting takes 0.2-0.4 us. Where two
workers share a CPU (more threads than CPUs: ``TAICHI_DEM_THREADS`` above the
affinity mask or the cgroup quota, or other busy processes), the spinner only
burns the time slice the other worker needs, and each meeting lasted until the
scheduler switched them (5 ms on the 2-CPU VM this was written on). So after
``YIELD_AFTER`` spins, more than any meeting of workers with a CPU each was seen
to take, the waiter calls ``sched_yield`` between its checks (Linux x86-64; see
:func:`yield_available`; ``TAICHI_DEM_BARRIER_YIELD=0`` compiles the spin only).
Nothing else changes: the workers' arithmetic, and so their bits, are the same.
"""

import ctypes
import os
import platform
import sys
import warnings

import numpy as np
import taichi as ti

from . import pinning

STRIDE = 512            # Taichi's CPU chunk: iteration w * STRIDE is the first of chunk w
SPIN_LIMIT = 1 << 28    # spins before a barrier gives up (seconds: only a broken launch gets there)
YIELD_AFTER = 1 << 14   # spins (2-5 ns each) before a waiting worker gives its CPU away between checks
YIELD_SPINS = 256       # what one yield (a system call: ~2 us here) counts against the spin limit
PAD = 16                # i32 entries between two workers' counters (a cache line each)
BARRIERS_PER_REBUILD = 16   # at least those of HashGrid.build_lists (13), plus one per mesh

_checked: dict = {}


@ti.data_oriented
class WorkerTeam:
    """Barrier fields of a team of ``workers`` CPU workers (1: no barrier at all)."""

    def __init__(self, group, workers: int, spin_limit: int = SPIN_LIMIT, yield_after: int | None = YIELD_AFTER):
        self.workers = workers
        self.spin_limit = spin_limit
        self.yield_after = yield_after          # None: spin only
        self.arrived = group.scalar(ti.i32)     # arrivals at barriers in this launch
        self.zero = group.scalar(ti.i32)        # 0, read at run time (an atomic add of a literal 0 is folded away)
        self.failed = group.scalar(ti.i32)      # 1 when a barrier gave up
        self.passed = group.scalar(ti.i32, (workers * PAD,))   # barriers worker w passed, at w * PAD

    def reset(self):
        """Zero the fields (a new field need not be zero off the CPU)."""
        _clear(self)

    def cleared(self) -> list:
        """``(field, values)`` pairs that :meth:`reset` the fields, for a host write."""
        return [(self.arrived, 0), (self.zero, 0), (self.failed, 0),
                (self.passed, np.zeros(self.workers * PAD, np.int32))]

    @ti.func
    def clear(self):
        """:meth:`reset` inside a kernel (before its loops)."""
        self.arrived[None] = 0
        self.zero[None] = 0
        self.failed[None] = 0
        ti.loop_config(serialize=True)      # a few entries: no hand-off to the thread pool
        for k in range(self.workers * PAD):
            self.passed[k] = 0

    @ti.func
    def start(self):
        """At the top of a launch, before its workers' loop: no arrivals, no barrier passed."""
        self.arrived[None] = 0
        ti.loop_config(serialize=True)      # one entry a worker: no hand-off to the thread pool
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

    def yields(self) -> bool:
        """Whether this team's barrier, compiled now, gives the CPU away after ``yield_after`` spins."""
        return self.yield_after is not None and yield_available()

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
                if ti.static(self.yields()):
                    if spins > ti.static(self.yield_after):
                        ti.static(_call_yield())
                        spins += ti.static(YIELD_SPINS - 1)
            if spins >= ti.static(self.spin_limit):
                self.failed[None] = 1


# --- giving the CPU away from inside a kernel -------------------------------------------------
# A worker that waits long at a barrier is most likely sharing its CPU with the worker it waits
# for (more workers than CPUs: an affinity mask, a quota or other busy processes): spinning on
# then only burns the time slice the other one needs. Taichi can call a C function from a CPU
# kernel by address (an ExternalFuncCallStmt), but it compiles the address in as a constant and
# its offline cache does not key on it: a kernel cached with libc's sched_yield at one address
# jumps to a random one in the next process (libc moves with ASLR; this crashed, tried). So the
# kernels call a stub at an address fixed for every process, one page mapped there that jumps
# on to this process's sched_yield. The address is also passed as an (ignored) argument, which
# puts it in the cache key. Linux on x86-64 only; elsewhere, or where the page cannot be had,
# the barrier spins only, as before.
_STUB_AT = 0x3D7A_5E00_0000      # below PIE executables and their heap (0x55...), far from mmap's (0x7f...)
_PAGE = 4096
_stub = None                     # the stub's address once tried: 0 where there is none


def _map_stub() -> int:
    if sys.platform != "linux" or platform.machine().lower() not in ("x86_64", "amd64"):
        return 0
    if os.environ.get("TAICHI_DEM_BARRIER_YIELD") == "0":
        return 0
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        target = ctypes.cast(libc.sched_yield, ctypes.c_void_p).value
        mmap, munmap, mprotect = libc.mmap, libc.munmap, libc.mprotect
    except (OSError, AttributeError):
        return 0
    mmap.restype = ctypes.c_void_p
    mmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_long]
    munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
    mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    read, write, execute = 1, 2, 4
    private, anonymous, fixed_noreplace = 0x02, 0x20, 0x100000   # MAP_FIXED_NOREPLACE: Linux >= 4.17
    page = mmap(_STUB_AT, _PAGE, read | write, private | anonymous | fixed_noreplace, -1, 0)
    if page != _STUB_AT:         # taken (EEXIST), or an older kernel that took the address as a hint
        if page not in (None, ctypes.c_void_p(-1).value):
            munmap(page, _PAGE)
        return 0
    code = b"\x48\xb8" + target.to_bytes(8, "little") + b"\xff\xe0"   # movabs rax, sched_yield; jmp rax
    ctypes.memmove(page, code, len(code))
    if mprotect(page, _PAGE, read | execute) != 0:
        munmap(page, _PAGE)
        return 0
    return page


def yield_available() -> bool:
    """Whether kernels compiled now can give the CPU away at a barrier (Linux x86-64, CPU arch)."""
    global _stub
    if ti.lang.impl.current_cfg().arch != ti.x64:
        return False
    if _stub is None:
        _stub = _map_stub()
    return _stub != 0


def _call_yield():
    """Emit a call of sched_yield() (through the stub) at this point of the kernel being compiled."""
    from taichi._lib import core as _ti_core
    from taichi.lang import impl
    from taichi.lang.expr import Expr, make_expr_group
    runtime = impl.get_runtime()
    runtime.compiling_callable.ast_builder().insert_external_func_call(
        _stub, "", "", "", make_expr_group([Expr(_stub, dtype=ti.i64)]), make_expr_group([]),
        _ti_core.DebugInfo(runtime.get_current_src_info()))
    return True


@ti.kernel
def _clear(team: ti.template()):
    team.clear()


@ti.kernel
def _meet(team: ti.template(), rounds: ti.i32) -> ti.i32:
    team.clear()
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
        from .field_groups import FieldGroup
        group = FieldGroup()
        team = WorkerTeam(group, threads, spin_limit=1 << 22)
        group.finalize()
        failed = _meet(team, 100)
        if not failed:
            # the threads that ran the meeting, pinned one to a CPU where they fill the mask
            pinning.pin_team_threads(lambda meetings: _meet(team, meetings), threads)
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
