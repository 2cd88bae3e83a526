"""The contact pool: candidate pairs, each stored once, with its history and loads.

Half lists: row ``partner[i, :count[i]]`` holds the partners ``j > i`` within
the Verlet reach ``R_i + R_j + skin`` at the last rebuild, sorted by ``j``.
Each listed pair owns one *slot* of the flat per-pair arrays: pair ``(i, k)``
is slot ``start[i] + k``, where ``start`` is the prefix sum of the counts, so a
grain's pairs sit side by side and the arrays hold ``slots`` entries, set by the
number of pairs (8 N, or ``contacts_per_grain`` N, to start with, grown by 1.25 times what
a rebuild needs when it falls short; never shrunk), not N times the longest list. Each grain also has an
*incoming* list: ``incoming[j, s]`` is the slot of every pair whose partner is
``j``, ascending, so that loads are gathered per grain without float atomics
and in a fixed order (runs are reproducible with any thread count).

Per slot and step: ``touching`` (1 while the grains overlap), the pair's force
on i ``pair_force`` [N] (on j: its negative) and its torque on the partner j
``partner_torque`` [N m]: ``R_j * lever - tau_r``, where ``lever = -(n x F_t)``
is the tangential force's moment per unit lever arm and ``tau_r`` the rolling
torque on i. Only these six numbers per pair travel from the pair loop to the
gather, which adds every listed slot's: the loads of a slot whose pair does not
touch are zero (written when the grains part, and when a rebuild fills the slot).

History: ``xi_t`` [m] (tangential on), ``theta_r`` [rad] (rolling "sds") and
``theta_tw`` [rad] (twisting "sds"), kept while the grains touch, zeroed when
they part, dropped when the pair leaves the lists. The ``old_*`` fields keep the
previous build's lists, so a rebuild carries each surviving pair's history into
its new slot.

Capacity: ``capacity`` is the longest half or incoming list a grain may have,
``slots`` the pairs the pool holds in all. When a rebuild needs more of either,
it reports it, and the simulation allocates a larger pool (``grown``), carries
the old lists over and rebuilds; nothing is dropped silently. Start larger with
``Simulation(..., contacts_per_grain=K)`` (K per grain, and K N slots); the default is
rows of 16 and 8 N slots, room for a dense packing of equal grains.

On the host the lists read as dense ``(N, capacity)`` arrays (:meth:`dense`),
the form checkpoints store.
"""
import math

import numpy as np
import taichi as ti

from ..core import host_copies
from ..core.field_groups import FieldGroup
from ..core.loop_exits import no_index
from ..laws import registry
from .scan import exclusive_scan, n_blocks


# The pool before its first build when Simulation's contacts_per_grain is not given: rows of 16
# partners, since in cell order a grain's half (or incoming) list can hold nearly all its
# neighbours (12 for one grain of a settled bed of 10 000 equal grains, skin 0.2 R), and 8
# pairs a grain on average (that bed lists 5.8). A pool that grows during a run compiles the
# step kernel again (seconds) for its new fields.
ROWS_TO_START = 16
PAIRS_PER_GRAIN_TO_START = 8


def pool_start_size(n: int, contacts_per_grain: int | None, slots: int | None) -> tuple:
    """``(rows, slots)`` of the pool of ``n`` grains before its first build: ``contacts_per_grain``
    K gives rows of K and K n slots (``None``: the defaults above); ``slots``, when given (a
    resumed run's pool), is kept."""
    if contacts_per_grain is None:
        rows, per_grain = ROWS_TO_START, PAIRS_PER_GRAIN_TO_START
    else:
        rows = per_grain = contacts_per_grain
    return rows, (max(1, per_grain * n) if slots is None else slots)


def may_save(save_old) -> bool:
    """Whether a rebuild given ``save_old`` (True, False, or a run-time 0 / 1) may save the
    lists: decided when the kernel is compiled."""
    return save_old is not False


@ti.func
def save_flag(save_old: ti.template()):
    """1 if a rebuild given ``save_old`` saves the lists: True gives 1, a run-time 0 / 1 itself
    (call it where :func:`may_save`)."""
    save = 1
    if ti.static(not isinstance(save_old, bool)):
        save = save_old
    return save


@ti.data_oriented
class ContactPool:
    """Half lists of at most ``capacity`` partners per grain, ``slots`` pairs in all."""

    # per-slot history fields (None when off), as the laws declare them: xi_t, theta_r, theta_tw
    HISTORIES = tuple(h.name for h in registry.histories())

    def __init__(self, n: int, capacity: int, real, effects, slots: int | None = None):
        self.n = n
        self.capacity = capacity
        self.slots = max(1, capacity * n if slots is None else slots)
        self.real = real
        self.tangential = effects.tangential
        self.rolling_history = effects.rolling_history
        self.twisting_history = effects.twisting_history
        self.rolling_torque = effects.rolling is not None or self.twisting_history
        self.has_history = self.tangential or self.rolling_history or self.twisting_history
        self.has_torque = self.tangential or self.rolling_torque
        self._group = FieldGroup()
        g = self._group
        rows, flat = (n, capacity), (self.slots,)
        # per grain: its lists
        self.count = g.scalar(ti.i32, (n,))        # pairs (i, j > i) of grain i
        self.start = g.scalar(ti.i32, (n,))        # slot of grain i's first pair
        self.in_count = g.scalar(ti.i32, (n,))     # pairs (i < j, j) of grain j
        self.partner = g.scalar(ti.i32, rows)      # partner index j, ascending
        self.incoming = g.scalar(ti.i32, rows)     # slots of the pairs naming j, ascending
        self.used = g.scalar(ti.i32)               # slots the lists of the last build need
        self.block_sum = g.scalar(ti.i32, (n_blocks(n),))
        # per slot: the pair's flag, loads and history
        self.touching = g.scalar(ti.i32, flat)                                   # 1 while the pair overlaps
        self.pair_force = g.vector(real, flat)                                   # force on i [N]
        self.partner_torque = g.vector(real, flat) if self.has_torque else None  # torque on j [N m]
        self.xi_t = g.vector(real, flat) if self.tangential else None            # [m]
        self.theta_r = g.vector(real, flat) if self.rolling_history else None    # [rad]
        self.theta_tw = g.scalar(real, flat) if self.twisting_history else None  # [rad]
        if self.has_history:
            self.old_count = g.scalar(ti.i32, (n,))
            self.old_start = g.scalar(ti.i32, (n,))
            self.old_partner = g.scalar(ti.i32, rows)
            self.old_xi_t = g.vector(real, flat) if self.tangential else None
            self.old_theta_r = g.vector(real, flat) if self.rolling_history else None
            self.old_theta_tw = g.scalar(real, flat) if self.twisting_history else None
        g.finalize()

    def bytes_per_grain(self) -> int:
        """Memory [bytes] of this pool per grain."""
        width = 4 if self.real == ti.f32 else 8
        vectors = 1 + int(self.has_torque)                                      # loads
        vectors += 2 * (int(self.tangential) + int(self.rolling_history))       # history, both buffers
        scalars = 2 * int(self.twisting_history)
        per_slot = 4 + width * (3 * vectors + scalars)                          # touching + reals
        rows = 2 + int(self.has_history)                                        # partner, incoming, old
        per_grain = 4 * (3 + 2 * int(self.has_history)) + 4 * rows * self.capacity
        return round(per_grain + per_slot * self.slots / self.n)

    def grown(self, needed: int, needed_slots: int, effects):
        """A pool for lists of ``needed`` pairs per grain and ``needed_slots`` in all (each grown
        with x1.25 headroom where it falls short)."""
        capacity = self.capacity
        if needed > capacity:
            capacity = max(capacity + 4, int(math.ceil(needed * 1.25 / 4.0)) * 4)
        slots = self.slots
        if needed_slots > slots:
            slots = max(slots + self.n, int(math.ceil(needed_slots * 1.25)))
        return ContactPool(self.n, capacity, self.real, effects, slots)

    def fits(self, needed: int) -> bool:
        """Whether the last build's lists (``needed`` pairs for the longest) fit this pool."""
        return needed <= self.capacity and int(self.used[None]) <= self.slots

    def destroy(self):
        self._group.destroy()

    # --- host views: dense (N, capacity) arrays -------------------------------------------

    def _dense_index(self, count, start):
        k = np.arange(self.capacity)
        listed = k[None, :] < count[:, None]
        return listed, np.where(listed, start[:, None] + k[None, :], 0)

    def dense(self, name: str) -> np.ndarray:
        """Slot field ``name`` (``touching``, ``xi_t``, ...) as an ``(N, capacity, ...)`` array,
        zero past each grain's count."""
        return self.dense_lists([name])[2][name]

    def dense_lists(self, names) -> tuple:
        """``(count, partner, values)``: the lists, and each slot field of ``names`` as a dense
        ``(N, capacity, ...)`` array (zero past each grain's count), read in one go."""
        names = list(names)
        count, start, partner, *flat = host_copies.read(
            [self.count, self.start, self.partner] + [getattr(self, name) for name in names])
        listed, index = self._dense_index(count, start)
        values = {}
        for name, slots in zip(names, flat):
            values[name] = slots[index]
            values[name][~listed] = 0
        return count, partner, values

    def set_dense(self, name: str, values: np.ndarray):
        """Write slot field ``name`` from an ``(N, capacity, ...)`` array (the current lists)."""
        field = getattr(self, name)
        count, start, flat = host_copies.read([self.count, self.start, field])
        listed, index = self._dense_index(count, start)
        flat[index[listed]] = np.asarray(values)[listed]
        host_copies.write([(field, flat)])

    def put_old(self, count: np.ndarray, partner: np.ndarray, history: dict):
        """Dense saved lists (``count`` (N,), ``partner`` (N, K), ``history`` name -> (N, K, ...))
        into the "previous build" buffers, for the next rebuild to carry their history."""
        if not self.has_history:
            return
        k = partner.shape[1]
        count = np.asarray(count, dtype=np.int32)
        start = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int32)
        listed = np.arange(k)[None, :] < count[:, None]
        index = (start[:, None] + np.arange(k)[None, :])[listed]
        rows = np.zeros((self.n, self.capacity), dtype=np.int32)
        rows[:, :k] = partner
        pairs = [(self.old_count, count), (self.old_start, start), (self.old_partner, rows)]
        for h, values in history.items():
            field = getattr(self, f"old_{h}")
            flat = np.zeros(field.shape + ((3,) if values.ndim == 3 else ()), dtype=values.dtype)
            flat[index] = values[listed]
            pairs.append((field, flat))
        host_copies.write(pairs)

    # --- device ----------------------------------------------------------------------------

    @ti.func
    def save_lists(self, i):
        """Copy grain i's list and history into the ``old_*`` buffers."""
        if ti.static(self.has_history):
            c = self.count[i]
            base = self.start[i]
            self.old_count[i] = c
            self.old_start[i] = base
            for k in range(c):
                j = self.partner[i, k]
                if no_index(j):         # never: a second exit keeps LLVM from unrolling (loop_exits)
                    break
                self.old_partner[i, k] = j
                if ti.static(self.tangential):
                    self.old_xi_t[base + k] = self.xi_t[base + k]
                if ti.static(self.rolling_history):
                    self.old_theta_r[base + k] = self.theta_r[base + k]
                if ti.static(self.twisting_history):
                    self.old_theta_tw[base + k] = self.theta_tw[base + k]

    @ti.func
    def assign_slots(self, go: ti.template(), serial: ti.template(), plan: ti.template(), w):
        """``start`` from the counts, and ``used``: the slots the lists need."""
        exclusive_scan(self.count, self.start, self.block_sum, self.used, self.n, go, serial, plan, w)

    @ti.func
    def sort_row(self, table: ti.template(), i, n_slots):
        """Insertion sort of ``table[i, :n_slots]``, ascending."""
        for k in range(1, n_slots):
            v = table[i, k]
            if no_index(v):             # never: a second exit keeps LLVM from unrolling (loop_exits)
                break
            m = k - 1
            while m >= 0 and table[i, m] > v:
                table[i, m + 1] = table[i, m]
                m -= 1
            table[i, m + 1] = v

    @ti.func
    def carry_history(self, i, old: ti.template()):
        """Give each of grain i's slots the history its pair had in ``old``'s saved lists.

        Both lists are sorted by partner, so this is a merge. New pairs start at
        zero; carried pairs are flagged touching, so that the next step drops
        their history if they no longer overlap. A grain whose slots lie past
        ``slots`` (the pool is about to grow) is skipped.
        """
        base = self.start[i]
        if base + self.count[i] <= self.slots:
            p = 0
            old_n = 0
            old_base = 0
            if ti.static(self.has_history):
                old_n = old.old_count[i]
                old_base = old.old_start[i]
            for k in range(self.count[i]):
                found = 0
                if ti.static(self.has_history):
                    j = self.partner[i, k]
                    if no_index(j):     # never: a second exit keeps LLVM from unrolling (loop_exits)
                        break
                    while p < old_n and old.old_partner[i, p] < j:
                        p += 1
                    if p < old_n and old.old_partner[i, p] == j:
                        found = 1
                s = base + k
                self.touching[s] = found
                # zero loads until the pair is next evaluated: the gather adds every slot's
                self.pair_force[s] = ti.Vector.zero(self.real, 3)
                if ti.static(self.has_torque):
                    self.partner_torque[s] = ti.Vector.zero(self.real, 3)
                if ti.static(self.tangential):
                    xi = ti.Vector.zero(self.real, 3)
                    if found:
                        xi = old.old_xi_t[old_base + p]
                    self.xi_t[s] = xi
                if ti.static(self.rolling_history):
                    th = ti.Vector.zero(self.real, 3)
                    if found:
                        th = old.old_theta_r[old_base + p]
                    self.theta_r[s] = th
                if ti.static(self.twisting_history):
                    tw = ti.cast(0, self.real)
                    if found:
                        tw = old.old_theta_tw[old_base + p]
                    self.theta_tw[s] = tw
