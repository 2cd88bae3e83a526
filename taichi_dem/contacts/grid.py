"""Neighbour search: a hashed uniform grid, filled by a counting sort.

Cells are cubes of side at least ``2 R_max + skin`` (exactly tiling each
periodic axis), so every pair within the Verlet reach ``R_i + R_j + skin``
lies in the same or an adjacent cell. Cell coordinates are hashed into a
table of ``2^k >= 2N`` buckets, so the domain is unbounded (a drum far from
the origin costs nothing extra); a bucket may hold grains of several cells,
and a grain is taken as a neighbour only if its own cell is the one being
scanned, so hash collisions never duplicate a pair.

One rebuild is one pass of loops (a kernel of its own on the host and on a
GPU, or, on the CPU, run by the step's workers inside the step launch): save
the old lists, count grains per bucket, prefix-sum the counts (per block in parallel, then the block sums),
scatter grain indices, build each grain's sorted half list (partners
``j > i``), give the pairs their slots (a prefix sum of the counts) carrying
the history over, then the sorted incoming lists. The lists are rebuilt when any grain has moved more than
``skin / 2`` since the last build.
"""

import math

import numpy as np
import taichi as ti

from ..core import host_copies
from ..core.field_groups import FieldGroup
from ..core.loop_exits import no_index
from ..core.workers import WHOLE
from ..core.cell_hash import hash_cell
from .pool import may_save, save_flag
from .scan import SCAN_BLOCK, exclusive_scan


@ti.data_oriented
class HashGrid:
    """Bucket arrays of the counting sort for ``n`` grains."""

    def __init__(self, n: int, cell_size: float, skin: float, periodic, real, serial: bool = False):
        self.n = n
        self.serial = serial            # run the loops on one thread (small scenes on the CPU)
        self.real = real
        self.periodic = periodic
        self.n_buckets = max(SCAN_BLOCK, 1 << int(math.ceil(math.log2(max(2 * n, 2)))))
        self.n_blocks = self.n_buckets // SCAN_BLOCK
        cells = []
        sizes = []
        for a in range(3):
            if periodic.flags[a]:
                m = periodic.cells_along(a, cell_size)
                if m < 3:
                    raise ValueError(
                        f"periodic length along {'xyz'[a]} is {periodic.length_values[a]:.4g} m; "
                        f"it must be at least 3 grid cells = 3 x (2 R_max + skin) = {3 * cell_size:.4g} m")
                cells.append(m)
                sizes.append(periodic.length_values[a] / m)
            else:
                cells.append(0)
                sizes.append(cell_size)
        self.cells_per_axis = tuple(cells)   # periodic axes only (0 elsewhere)
        self.cell_sizes = tuple(sizes)
        self.skin_value = skin
        g = self._group = FieldGroup()
        self.inv_cell = g.vector(real)                      # 1 / cell side per axis [1/m]
        self.origin = g.vector(real)                        # grid origin [m]
        self.skin = g.scalar(real)                          # Verlet skin [m]
        self.cell = g.vector(ti.i32, (n,))                  # cell coordinates of grain i
        self.bucket = g.scalar(ti.i32, (n,))                # hash bucket of grain i
        self.bucket_count = g.scalar(ti.i32, (self.n_buckets,))
        self.bucket_start = g.scalar(ti.i32, (self.n_buckets,))
        self.cursor = g.scalar(ti.i32, (self.n_buckets,))
        self.block_sum = g.scalar(ti.i32, (self.n_blocks,))
        self.filled = g.scalar(ti.i32)                      # grains in the buckets (the scan's total)
        self.sorted = g.scalar(ti.i32, (n,))                # grain indices grouped by bucket
        self.max_needed = g.scalar(ti.i32)                  # most candidates any grain had
        self.go = g.scalar(ti.i32)                          # 1: this launch rebuilds (see build_lists)
        g.finalize()

    def write_geometry(self):
        """Write the cell sides, the origin and the skin (once the trees written with them are
        declared: on the CPU a host write, which finds where they all lie at once; else a kernel)."""
        inv_cell = [1.0 / s for s in self.cell_sizes]
        origin = [self.periodic.lo_values[a] if self.periodic.flags[a] else 0.0 for a in range(3)]
        if not host_copies.write_through_views([(self.inv_cell, np.array(inv_cell)),
                                                (self.origin, np.array(origin)), (self.skin, self.skin_value)]):
            self._set_geometry(inv_cell, origin, self.skin_value)

    @ti.kernel
    def _set_geometry(self, inv_cell: ti.types.vector(3, ti.f64), origin: ti.types.vector(3, ti.f64),
                      skin: ti.f64):
        # off the CPU: one kernel for the three (a host write of a 0-d field compiles one per field)
        for a in ti.static(range(3)):
            self.inv_cell[None][a] = ti.cast(inv_cell[a], self.real)
            self.origin[None][a] = ti.cast(origin[a], self.real)
        self.skin[None] = ti.cast(skin, self.real)

    def destroy(self):
        self._group.destroy()

    @ti.func
    def hash(self, c):
        return hash_cell(c, self.n_buckets)

    @ti.func
    def wrap_cell(self, c):
        for a in ti.static(range(3)):
            if ti.static(self.periodic.flags[a]):
                m = ti.static(self.cells_per_axis[a])
                c[a] = (c[a] % m + m) % m
        return c

    @ti.func
    def cell_of(self, r):
        c = ti.Vector([0, 0, 0])
        for a in ti.static(range(3)):
            c[a] = ti.cast(ti.floor((r[a] - self.origin[None][a]) * self.inv_cell[None][a]), ti.i32)
        return self.wrap_cell(c)

    @ti.kernel
    def build(self, state: ti.template(), pool: ti.template(), old: ti.template(),
              save_old: ti.i32) -> ti.i32:
        """Rebuild every grain's partner list into ``pool``; return the largest count needed.

        ``old`` holds the previous lists in its ``old_*`` buffers (saved first when
        ``save_old`` is 1: a run-time flag, so that one kernel serves both);
        ``pool.fits(returned)`` says whether the pool must grow (a row too short, or more
        pairs than ``pool.slots``).
        """
        self.go[None] = 1
        self.max_needed[None] = 0
        self.build_lists(state, pool, old, save_old, WHOLE, 0)
        return self.max_needed[None]

    @ti.func
    def build_lists(self, state: ti.template(), pool: ti.template(), old: ti.template(),
                    save_old: ti.template(), plan: ti.template(), w):
        """The rebuild's loops, each a no-op unless ``go`` is 1 (so a GPU can queue a rebuild
        after every step and let the step's own flag decide: step_kernels.rebuild_queued).

        ``plan`` runs the loops: ``WHOLE``, each a top-level loop of the kernel (``w = 0``);
        or a :class:`~taichi_dem.core.workers.WorkerTeam`, whose worker ``w`` runs its share of
        each loop and meets the others after it (the rebuild loop of the CPU step kernel).
        ``max_needed`` must be zeroed before (by one worker, before a barrier)."""
        serial = ti.static(self.serial)
        # 1. keep the previous lists and their history (``save_old``: True, False, or a run-time
        #    0 / 1, as the rebuild loop of the CPU step kernel gets it)
        if ti.static(may_save(save_old)):
            save = save_flag(save_old)
            lo_s, hi_s = plan.span(w, self.n)
            ti.loop_config(serialize=serial)
            for i in range(lo_s, hi_s):
                if self.go[None] == 1 and save != 0:
                    pool.save_lists(i)
        # 2. count grains per bucket
        lo_b, hi_b = plan.span(w, self.n_buckets)
        ti.loop_config(serialize=serial)
        for b in range(lo_b, hi_b):
            if self.go[None] == 1:
                self.bucket_count[b] = 0
                self.cursor[b] = 0
        plan.sync(w)
        lo, hi = plan.span(w, self.n)
        ti.loop_config(serialize=serial)
        for i in range(lo, hi):
            if self.go[None] == 0:
                continue
            pool.in_count[i] = 0
            r = state.position[i]
            state.position_at_build[i] = r
            c = self.cell_of(r)
            self.cell[i] = c
            b = self.hash(c)
            self.bucket[i] = b
            ti.atomic_add(self.bucket_count[b], 1)
        plan.sync(w)
        # 3. bucket starts: the exclusive prefix sum of the counts
        exclusive_scan(self.bucket_count, self.bucket_start, self.block_sum, self.filled, self.n_buckets,
                       self.go, serial, plan, w)
        # 4. scatter grain indices into their buckets
        ti.loop_config(serialize=serial)
        for i in range(lo, hi):
            if self.go[None] == 0:
                continue
            b = self.bucket[i]
            slot = ti.atomic_add(self.cursor[b], 1)
            self.sorted[self.bucket_start[b] + slot] = i
        plan.sync(w)
        # 5. each grain's partners j > i within reach, sorted
        ti.loop_config(serialize=serial)
        for i in range(lo, hi):
            if self.go[None] == 0:
                continue
            r_i = state.position[i]
            reach_i = state.radius[i] + self.skin[None]
            c_i = self.cell[i]
            found = 0
            for o in range(27):
                nc = self.wrap_cell(c_i + ti.Vector([o % 3 - 1, (o // 3) % 3 - 1, o // 9 - 1]))
                b = self.hash(nc)
                for idx in range(self.bucket_start[b], self.bucket_start[b] + self.bucket_count[b]):
                    j = self.sorted[idx]
                    if no_index(j):     # never: a second exit keeps LLVM from unrolling (loop_exits)
                        break
                    c_j = self.cell[j]
                    if j > i and c_j[0] == nc[0] and c_j[1] == nc[1] and c_j[2] == nc[2]:
                        d = self.periodic.min_image(r_i - state.position[j])
                        reach = reach_i + state.radius[j]
                        if d.norm_sqr() < reach * reach:
                            if found < pool.capacity:
                                pool.partner[i, found] = j
                            found += 1
            ti.atomic_max(self.max_needed[None], found)
            kept = ti.min(found, pool.capacity)
            pool.count[i] = kept
            pool.sort_row(pool.partner, i, kept)
        plan.sync(w)
        # 6. each grain's slots, then its pairs' history carried over into them
        pool.assign_slots(self.go, serial, plan, w)
        ti.loop_config(serialize=serial)
        for i in range(lo, hi):
            if self.go[None] == 1:
                pool.carry_history(i, old)
        # 7. incoming lists: the slots naming each grain as partner, sorted. One iteration per
        #    slot (i, k), not a loop over k inside grain i's iteration: Mesa's lavapipe
        #    (22.3) cuts a loop nested in a parallel loop short (after 2-3 iterations) when
        #    its body holds an integer atomic, which dropped every third partner's pair from
        #    the incoming lists (its load on the partner was never applied). Keep atomics out
        #    of nested loops (see tests/test_contact_pool.py::test_incoming_lists_*).
        ti.loop_config(serialize=serial)
        for i, k in ti.ndrange((lo, hi), pool.capacity):
            if self.go[None] == 1 and k < pool.count[i]:
                j = pool.partner[i, k]
                s = ti.atomic_add(pool.in_count[j], 1)
                if s < pool.capacity:
                    pool.incoming[j, s] = pool.start[i] + k
        plan.sync(w)
        ti.loop_config(serialize=serial)
        for j in range(lo, hi):
            if self.go[None] == 0:
                continue
            needed = pool.in_count[j]
            ti.atomic_max(self.max_needed[None], needed)
            kept = ti.min(needed, pool.capacity)
            pool.in_count[j] = kept
            pool.sort_row(pool.incoming, j, kept)
        plan.sync(w)
