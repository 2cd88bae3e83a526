"""Spatial ordering of the grains, so that neighbours are near in memory.

A simulation stores its grains in *cell order*: by the grid cell (of the
neighbour search's size) that holds them, lexicographically: the non-periodic
axes first, the grains' longest extent first among them, the periodic axes
last (measured on the 10 000-grain bed and the 928-grain periodic drum, two
workers: crossing a periodic axis first cost 7-20 %, a Morton curve 17 %). Two things follow:

* a grain's partners sit within a few slabs of cells of it in every field,
  so the pair loop and the gather read memory that is already in cache;
* the CPU workers (:mod:`taichi_dem.core.workers`) own contiguous index ranges,
  which in cell order are slabs across the longest non-periodic axis: domains
  with small faces, like MPI ranks on a 1-D processor grid.

A flowing scene mixes the grains, so the order is renewed every
``sort_every`` steps (at the next rebuild; LAMMPS's ``atom_modify sort``,
HOOMD's sorter). Users never see the order: snapshots, checkpoints and error
messages speak of the grains by the indices they were added with.

The functions here work on numpy arrays on the host; renewing the order
costs about one rebuild.
"""
import numpy as np

from ..core import host_copies
from ..laws import registry

# how each pair history changes when the pair's two grains swap roles (i <-> j), as each
# law declares it: xi_t and theta_r follow the relative motion of i against j (negated),
# theta_tw the relative spin about the normal, whose two factors both change sign (kept)
SWAP_SIGN = {h.name: h.swap_sign for h in registry.histories()}


def cell_order(position: np.ndarray, cell_size: float, periodic=(False, False, False)) -> np.ndarray:
    """The permutation ``perm`` that puts the grains in cell order: new index ``k``
    holds the grain at old index ``perm[k]``. Stable: grains of one cell keep
    their relative order.

    Args:
        position: (N, 3) centres [m] (in any fixed frame).
        cell_size: side of a cell [m] (> 0).
        periodic: per axis, whether it is periodic. Periodic axes are the least
            significant, so that the neighbours across a periodic boundary lie in the same
            slab (near in memory, on the same worker); otherwise longer extents first.
    """
    position = np.asarray(position, dtype=np.float64)
    lo = position.min(axis=0)
    cells = np.floor((position - lo) / cell_size).astype(np.int64)
    extent = position.max(axis=0) - lo
    major_first = sorted(range(3), key=lambda a: (bool(periodic[a]), -extent[a], a))
    # np.lexsort sorts by its last key first
    return np.lexsort(tuple(cells[:, a] for a in major_first[::-1]))


def permute_pairs(count: np.ndarray, partner: np.ndarray, histories: dict, perm: np.ndarray):
    """The half lists of the grains renumbered by ``perm`` (see :func:`cell_order`).

    Args:
        count: (N,) pairs listed per grain; partner: (N, K) partners ``j > i``.
        histories: name -> (N, K, ...) per-slot history (``xi_t``, ``theta_r``, ``theta_tw``).
        perm: new index k holds old grain ``perm[k]``.
    Returns:
        ``(count, partner, histories)`` in the new numbering: each pair in the row of
        its lower new index, rows sorted by partner, padded to the longest row (at
        least 1 slot); a pair whose grains swapped roles has its history turned by
        :data:`SWAP_SIGN`.
    """
    n, k = partner.shape
    new_of = np.empty(n, dtype=np.int64)
    new_of[perm] = np.arange(n)
    rows, slots = np.nonzero(np.arange(k)[None, :] < count[:, None])
    a = new_of[rows]
    b = new_of[partner[rows, slots]]
    swapped = a > b
    lo, hi = np.where(swapped, b, a), np.where(swapped, a, b)
    order = np.lexsort((hi, lo))
    lo, hi = lo[order], hi[order]
    new_count = np.bincount(lo, minlength=n).astype(count.dtype)
    width = max(1, int(new_count.max()) if len(new_count) else 1)
    first = np.concatenate(([0], np.cumsum(new_count)[:-1]))
    column = np.arange(len(lo)) - first[lo]
    new_partner = np.zeros((n, width), dtype=partner.dtype)
    new_partner[lo, column] = hi
    new_histories = {}
    for name, values in histories.items():
        pair_values = values[rows, slots][order]
        sign = np.where(swapped[order], SWAP_SIGN[name], 1.0).astype(values.dtype)
        pair_values = pair_values * sign.reshape((-1,) + (1,) * (pair_values.ndim - 1))
        out = np.zeros((n, width) + values.shape[2:], dtype=values.dtype)
        out[lo, column] = pair_values
        new_histories[name] = out
    return new_count, new_partner, new_histories



class GrainOrder:
    """Which grain each field index holds (``ids[k]``: the index grain k was added as), kept
    in cell order of cells of ``cell_size`` [m]; ``periodic``: the periodic axes."""

    def __init__(self, n: int, cell_size: float, periodic):
        self.ids = np.arange(n)
        self.cell_size = cell_size
        self.periodic = tuple(periodic)

    def start(self, arrays: tuple) -> tuple:
        """``arrays`` (position first, each per grain as added) put in cell order."""
        self.ids = cell_order(arrays[0], self.cell_size, self.periodic)
        return tuple(a[self.ids] for a in arrays)

    def renew(self, state, walls, contacts, always: bool = False):
        """Put the grains back in cell order: the grain fields of ``state``, the per-grain
        wall histories of ``walls`` and the pair lists of ``contacts`` (rebuilt, with their
        histories carried). Grains already in order only rebuild the lists, unless
        ``always`` (the benchmarks' warm-up, which compiles every kernel a renewal uses)."""
        (position,) = host_copies.read([state.position])     # the grain tree's copy kernel
        perm = cell_order(position[:state.n], self.cell_size, self.periodic)
        if not always and np.array_equal(perm, np.arange(state.n)):
            contacts.rebuild()
            return
        # the grain fields, and the per-grain wall histories (xi_t, theta_r, theta_tw)
        fields = [getattr(state, name) for name in state.FIELDS]
        fields += [getattr(walls, name) for name in SWAP_SIGN if getattr(walls, name) is not None]
        host_copies.write((field, values[perm]) for field, values in zip(fields, host_copies.read(fields)))
        self.ids = self.ids[perm]
        contacts.renumbered(perm)

    def as_added(self, values: np.ndarray) -> np.ndarray:
        """``values`` per field index, in the order the grains were added."""
        out = np.empty_like(values)
        out[self.ids] = values
        return out
