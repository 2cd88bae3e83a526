"""The contact pool: each grain's candidate partners, with their contact history.

Slot ``(i, k)`` for ``k < count[i]`` holds a partner ``j`` within the
Verlet reach ``R_i + R_j + skin`` at the last rebuild, sorted by ``j``. Only
such pairs occupy slots, so memory grows with the number of contacts (N x
capacity), not N^2. A pair is stored in both grains' lists, each side with
its own copy of the history (the partner's copy is the exact negative), so
forces are gathered per grain without float atomics.

History: ``xi_t`` [m] (tangential on) and ``theta_r`` [rad] (rolling "sds");
zero while the pair is not touching, dropped when the pair leaves the list.
The ``old_*`` fields keep the lists of the previous build, so that a rebuild
carries each surviving pair's history into its new slot.

Capacity: when a grain has more candidates than ``capacity``, the rebuild
reports it, and the simulation allocates a larger pool (``grown``), carries
the old lists over and rebuilds; nothing is dropped silently. Start larger
with ``Simulation(..., contacts_per_grain=K)``.
"""

import math

import taichi as ti

from ..fields import FieldGroup


@ti.data_oriented
class ContactPool:
    """Per-grain candidate lists of fixed ``capacity``, with history fields."""

    def __init__(self, n: int, capacity: int, real, effects):
        self.n = n
        self.capacity = capacity
        self.real = real
        self.tangential = effects.tangential
        self.rolling_history = effects.rolling_history
        self.has_history = self.tangential or self.rolling_history
        self._group = FieldGroup()
        g = self._group
        shape = (n, capacity)
        self.count = g.scalar(ti.i32, (n,))        # live slots of grain i
        self.partner = g.scalar(ti.i32, shape)     # partner index j, ascending
        self.xi_t = g.vector(real, shape) if self.tangential else None
        self.theta_r = g.vector(real, shape) if self.rolling_history else None
        if self.has_history:
            self.old_count = g.scalar(ti.i32, (n,))
            self.old_partner = g.scalar(ti.i32, shape)
            self.old_xi_t = g.vector(real, shape) if self.tangential else None
            self.old_theta_r = g.vector(real, shape) if self.rolling_history else None
        g.finalize()

    def bytes_per_grain(self) -> int:
        """Memory [bytes] of this pool per grain (both buffers)."""
        width = 4 if self.real == ti.f32 else 8
        per_slot = 4 + 3 * width * (int(self.tangential) + int(self.rolling_history))
        buffers = 2 if self.has_history else 1
        return buffers * (4 + self.capacity * per_slot)

    def grown(self, needed: int, effects):
        """A new, larger pool for ``needed`` partners per grain (x1.25 headroom, multiple of 4)."""
        capacity = max(self.capacity + 4, int(math.ceil(needed * 1.25 / 4.0)) * 4)
        return ContactPool(self.n, capacity, self.real, effects)

    def destroy(self):
        self._group.destroy()

    @ti.func
    def save_lists(self, i):
        """Copy grain i's lists and history into the ``old_*`` buffers."""
        if ti.static(self.has_history):
            c = self.count[i]
            self.old_count[i] = c
            for k in range(c):
                self.old_partner[i, k] = self.partner[i, k]
                if ti.static(self.tangential):
                    self.old_xi_t[i, k] = self.xi_t[i, k]
                if ti.static(self.rolling_history):
                    self.old_theta_r[i, k] = self.theta_r[i, k]

    @ti.func
    def sort_partners(self, i, n_slots):
        """Insertion sort of grain i's first ``n_slots`` partners, ascending."""
        for k in range(1, n_slots):
            j = self.partner[i, k]
            m = k - 1
            while m >= 0 and self.partner[i, m] > j:
                self.partner[i, m + 1] = self.partner[i, m]
                m -= 1
            self.partner[i, m + 1] = j

    @ti.func
    def carry_history(self, i, old: ti.template()):
        """Give each of grain i's slots the history its pair had in ``old``'s saved lists.

        Both lists are sorted by partner, so this is a merge. New pairs start at zero.
        """
        if ti.static(self.has_history):
            p = 0
            old_n = old.old_count[i]
            for k in range(self.count[i]):
                j = self.partner[i, k]
                while p < old_n and old.old_partner[i, p] < j:
                    p += 1
                found = p < old_n and old.old_partner[i, p] == j
                if ti.static(self.tangential):
                    xi = ti.Vector.zero(self.real, 3)
                    if found:
                        xi = old.old_xi_t[i, p]
                    self.xi_t[i, k] = xi
                if ti.static(self.rolling_history):
                    th = ti.Vector.zero(self.real, 3)
                    if found:
                        th = old.old_theta_r[i, p]
                    self.theta_r[i, k] = th
