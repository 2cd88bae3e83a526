"""Exclusive prefix sums on the device, in two levels: within blocks in parallel, then over
the block sums (the counting sort of the grid and the slot offsets of the contact pool)."""
import taichi as ti

from ..core.loop_exits import no_index

SCAN_BLOCK = 1024  # entries per block


def n_blocks(n: int) -> int:
    """Blocks of :data:`SCAN_BLOCK` that cover ``n`` entries."""
    return max(1, -(-n // SCAN_BLOCK))


@ti.func
def exclusive_scan(counts: ti.template(), starts: ti.template(), block_sum: ti.template(),
                   total: ti.template(), n: ti.template(), go: ti.template(), serial: ti.template(),
                   plan: ti.template(), w):
    """``starts[i] = counts[0] + ... + counts[i - 1]`` for ``i < n`` and ``total[None]`` the
    sum of all; each loop a no-op unless ``go[None]`` is 1. ``block_sum`` holds
    :func:`n_blocks` ``(n)`` entries. ``plan`` and ``w``: who runs the loops
    (:meth:`taichi_dem.contacts.grid.HashGrid.build_lists`); the counts must be final."""
    lo, hi = plan.span(w, block_sum.shape[0])
    ti.loop_config(serialize=serial)
    for blk in range(lo, hi):
        if go[None] == 1:
            s = 0
            # the block's own bounds (a loop of constant length with a test inside was
            # unrolled 32-fold), and a second exit that is never taken (see loop_exits)
            for i in range(blk * SCAN_BLOCK, ti.min((blk + 1) * SCAN_BLOCK, n)):
                c = counts[i]
                if no_index(c):
                    break
                starts[i] = s
                s += c
            block_sum[blk] = s
    plan.sync(w)
    one_lo, one_hi = plan.span(w, 1)
    ti.loop_config(serialize=serial)
    # at most one iteration, from 0, which tells LLVM so (it unrolled the loop 8-fold, see
    # loop_exits)
    for _ in range(ti.min(one_hi - one_lo, 1)):
        if go[None] == 1:
            s = 0
            for blk in range(block_sum.shape[0]):
                part = block_sum[blk]
                block_sum[blk] = s
                s += part
            total[None] = s
    plan.sync(w)
    lo_i, hi_i = plan.span(w, n)
    ti.loop_config(serialize=serial)
    for i in range(lo_i, hi_i):
        if go[None] == 1:
            starts[i] += block_sum[i // SCAN_BLOCK]
    plan.sync(w)
