"""A roofline estimate for a step: what the machine can do, and what a particle-step asks of it.

Ceilings, measured with Taichi kernels on the threads Taichi was given:

* f64 arithmetic: eight independent multiply-add chains per iteration (LLVM
  may pack them into one vector register, so this can be the vector peak; the
  step's kernels are mostly scalar code and cannot reach it);
* memory: a parallel copy of an f64 field of 2 to 512 MiB, counting the bytes
  read and written: 32 MiB is the "cache" ceiling (in cache on most servers),
  512 MiB (twice that in all) main memory; the sizes between show where the
  step's own data (about 1 kB a grain) leaves the cache.

Work per particle-step, counted by hand from ``forces/``,
``laws/`` and ``engine/step_kernels.py`` for the full model (normal, tangential, rolling
sds) in f64, one sqrt or division counted as one operation:

* a listed pair that does not touch: separation (minimum image), distance,
  compare: ~18 flops; reads the partner's position and radius (32 B);
* a touching pair, evaluated once: ~213 flops (geometry 38, normal 13,
  tangential 81, rolling 63, sums 18); reads the partner's velocity and spin
  and both histories, writes both histories, the pair's force and partner
  torque and its touching flag: ~196 B beyond the listed pair's;
* the partner's side of a listed pair in the gather (each is read, touching or
  not: a slot that does not touch holds zero loads): 6 flops, 52 B (slot index,
  force, torque);
* the grain itself: walls (a plane: 9 flops), update, flags: ~90 flops; reads
  and writes its state, loads and build position: ~340 B.

The bound is max(flops / flop ceiling, bytes / bandwidth); the gap to it is
the step's time over the bound.
"""
import time

import numpy as np
import taichi as ti

from ..core.field_groups import FieldGroup
from ..core.workers import STRIDE, WorkerTeam, team_size

FLOPS_LISTED, BYTES_LISTED = 18, 32
FLOPS_TOUCHING, BYTES_TOUCHING = 213, 196
FLOPS_GATHER, BYTES_GATHER = 6, 52
FLOPS_GRAIN, BYTES_GRAIN = 90, 340
_CHAINS = 8


def work_per_particle_step(listed_per_grain: float, touching_per_grain: float) -> tuple:
    """(flops, bytes) of one particle-step, for pairs per grain counted once per pair."""
    flops = listed_per_grain * (FLOPS_LISTED + FLOPS_GATHER) + touching_per_grain * FLOPS_TOUCHING + FLOPS_GRAIN
    nbytes = listed_per_grain * (BYTES_LISTED + BYTES_GATHER) + touching_per_grain * BYTES_TOUCHING + BYTES_GRAIN
    return flops, nbytes


def flop_ceiling(threads: int, iterations: int = 20_000_000) -> float:
    """f64 multiply-add rate [flop/s] of ``threads`` threads (vectorised where LLVM packs the chains).

    One task per thread, as the step's workers run (:mod:`taichi_dem.core.workers`): the tasks meet
    at a barrier first, so each has a thread of its own (Taichi's pool may otherwise hand both
    to the thread that wakes first). Best of 3 runs."""
    workers = team_size(threads)
    group = FieldGroup()
    team = WorkerTeam(group, workers)
    out = group.scalar(ti.f64, (workers * STRIDE,))
    group.finalize()

    @ti.kernel
    def fma(k: ti.i32):
        team.arrived[None] = 0
        for t in range(workers * STRIDE):
            if t % STRIDE == 0:
                team.barrier(1)
                acc = ti.Vector([1.0 + 1e-3 * (t + c) for c in ti.static(range(_CHAINS))], dt=ti.f64)
                for _ in range(k):
                    acc = acc * 0.9999999 + 1e-7
                out[t] = acc.sum()

    team.reset()
    fma(10)
    ti.sync()
    best = np.inf                 # best of 3: on a shared machine a core is now and then taken
    for _ in range(3):
        t0 = time.perf_counter()
        fma(iterations)
        ti.sync()
        best = min(best, time.perf_counter() - t0)
    group.destroy()
    return 2.0 * _CHAINS * iterations * workers / best


COPY_MIB = (2, 8, 32, 128, 512)     # copy sizes [MiB]: 32 is "cache", 512 "memory"


def bandwidth(megabytes: int, repeats: int = 5) -> float:
    """Copy rate [bytes/s] (read + write) of an f64 field of ``megabytes`` MiB, best of repeats."""
    n = megabytes * 2**20 // 8
    group = FieldGroup()
    a = group.scalar(ti.f64, (n,))
    b = group.scalar(ti.f64, (n,))
    group.finalize()

    @ti.kernel
    def copy():
        for i in range(n):
            b[i] = a[i]

    copy()
    ti.sync()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        copy()
        ti.sync()
        best = min(best, time.perf_counter() - t0)
    group.destroy()
    return 2.0 * n * 8 / best


def ceilings(threads: int) -> dict:
    """The measured ceilings: f64 flop/s, and copy bandwidth in cache and in main memory
    (``copy B/s``: MiB -> rate, for each of :data:`COPY_MIB`)."""
    copy = {mib: bandwidth(mib) for mib in COPY_MIB}
    return {"flop/s": flop_ceiling(threads), "cache B/s": copy[32], "memory B/s": copy[512], "copy B/s": copy}
