"""A second exit for a short loop, so that LLVM leaves it rolled.

On CPUs whose scheduling model has a loop buffer (most x86-64 ones), LLVM at -O3 unrolls a
loop whose trip count is known only at run time 8-fold, with a remainder loop before or
after it ("runtime unrolling"), but not a loop with a second exit. The rebuild's per-grain
loops (saving a grain's list, carrying its history over, sorting a row, reading a hash
bucket, a block of the prefix sum) are short and wait on memory. Unrolled, they were a quarter
of the CPU step kernel's code, which every new simulation compiles (docs/performance.md).

``if no_index(j): break``, in such a loop over list entries or counts ``j``, which are never
negative, is that exit. It is never taken, so what the loop computes is the same; it costs a compare
and a well-predicted branch per iteration.
"""
import taichi as ti


@ti.func
def no_index(entry):
    """True for a negative list entry or count, which no list holds."""
    return entry < 0
