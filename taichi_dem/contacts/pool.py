"""The contact pool: candidate pairs, each stored once, with its history and loads.

Half lists: slot ``(i, k)`` for ``k < count[i]`` holds a partner ``j > i``
within the Verlet reach ``R_i + R_j + skin`` at the last rebuild, sorted by
``j``. Only such pairs occupy slots, so memory grows with the number of
contacts (N x capacity), not N^2. Each grain also has an *incoming* list:
``incoming[j, s]`` is the flat slot ``i * capacity + k`` of every pair whose
partner is ``j``, sorted, so that loads are gathered per grain without float
atomics and in a fixed order (runs are reproducible with any thread count).

Per slot and step: ``touching`` (1 while the grains overlap), the pair's force
on i ``pair_force`` [N] (on j: its negative) and its torque on the partner j
``partner_torque`` [N m]: ``R_j * lever - tau_r``, where ``lever = -(n x F_t)``
is the tangential force's moment per unit lever arm and ``tau_r`` the rolling
torque on i. Only these six numbers per pair travel from the pair loop to the
gather.

History: ``xi_t`` [m] (tangential on), ``theta_r`` [rad] (rolling "sds") and
``theta_tw`` [rad] (twisting "sds"), kept while the grains touch, zeroed when they part, dropped when the pair
leaves the lists. The ``old_*`` fields keep the previous build's lists, so a
rebuild carries each surviving pair's history into its new slot.

Capacity: when a grain has more candidates (or incoming pairs) than
``capacity``, the rebuild reports it, and the simulation allocates a larger
pool (``grown``), carries the old lists over and rebuilds; nothing is dropped
silently. Start larger with ``Simulation(..., contacts_per_grain=K)``.
"""
import math

import taichi as ti

from ..fields import FieldGroup
from ..laws import registry


@ti.data_oriented
class ContactPool:
    """Half lists of fixed ``capacity`` per grain, with history and load fields."""

    # per-slot history fields (None when off), as the laws declare them: xi_t, theta_r, theta_tw
    HISTORIES = tuple(h.name for h in registry.histories())

    def __init__(self, n: int, capacity: int, real, effects):
        self.n = n
        self.capacity = capacity
        self.real = real
        self.tangential = effects.tangential
        self.rolling_history = effects.rolling_history
        self.twisting_history = effects.twisting_history
        self.rolling_torque = effects.rolling is not None or self.twisting_history
        self.has_history = self.tangential or self.rolling_history or self.twisting_history
        self._group = FieldGroup()
        g = self._group
        shape = (n, capacity)
        self.count = g.scalar(ti.i32, (n,))        # pairs (i, j > i) of grain i
        self.in_count = g.scalar(ti.i32, (n,))     # pairs (i < j, j) of grain j
        self.incoming = g.scalar(ti.i32, shape)    # flat slot i * capacity + k, ascending
        self.partner = g.scalar(ti.i32, shape)              # partner index j, ascending
        self.touching = g.scalar(ti.i32, shape)             # 1 while the pair overlaps
        self.pair_force = g.vector(real, shape)             # force on i [N]
        self.has_torque = self.tangential or self.rolling_torque
        self.partner_torque = g.vector(real, shape) if self.has_torque else None  # torque on j [N m]
        self.xi_t = g.vector(real, shape) if self.tangential else None            # [m]
        self.theta_r = g.vector(real, shape) if self.rolling_history else None    # [rad]
        self.theta_tw = g.scalar(real, shape) if self.twisting_history else None  # [rad]
        if self.has_history:
            self.old_count = g.scalar(ti.i32, (n,))
            self.old_partner = g.scalar(ti.i32, shape)
            self.old_xi_t = g.vector(real, shape) if self.tangential else None
            self.old_theta_r = g.vector(real, shape) if self.rolling_history else None
            self.old_theta_tw = g.scalar(real, shape) if self.twisting_history else None
        g.finalize()

    def bytes_per_grain(self) -> int:
        """Memory [bytes] of this pool per grain."""
        width = 4 if self.real == ti.f32 else 8
        vectors = 1 + int(self.has_torque)                                      # loads
        vectors += 2 * (int(self.tangential) + int(self.rolling_history))       # history, both buffers
        scalars = 2 * int(self.twisting_history)
        ints = 3 + int(self.has_history)                                        # partner, incoming, touching, old
        return 12 + self.capacity * (4 * ints + width * (3 * vectors + scalars))

    def grown(self, needed: int, effects):
        """A new, larger pool for ``needed`` pairs per grain (x1.25 headroom, multiple of 4)."""
        capacity = max(self.capacity + 4, int(math.ceil(needed * 1.25 / 4.0)) * 4)
        return ContactPool(self.n, capacity, self.real, effects)

    def destroy(self):
        self._group.destroy()

    @ti.func
    def save_lists(self, i):
        """Copy grain i's list and history into the ``old_*`` buffers."""
        if ti.static(self.has_history):
            c = self.count[i]
            self.old_count[i] = c
            for k in range(c):
                self.old_partner[i, k] = self.partner[i, k]
                if ti.static(self.tangential):
                    self.old_xi_t[i, k] = self.xi_t[i, k]
                if ti.static(self.rolling_history):
                    self.old_theta_r[i, k] = self.theta_r[i, k]
                if ti.static(self.twisting_history):
                    self.old_theta_tw[i, k] = self.theta_tw[i, k]

    @ti.func
    def sort_row(self, table: ti.template(), i, n_slots):
        """Insertion sort of ``table[i, :n_slots]``, ascending."""
        for k in range(1, n_slots):
            v = table[i, k]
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
        their history if they no longer overlap.
        """
        if ti.static(self.has_history):
            p = 0
            old_n = old.old_count[i]
            for k in range(self.count[i]):
                j = self.partner[i, k]
                while p < old_n and old.old_partner[i, p] < j:
                    p += 1
                found = p < old_n and old.old_partner[i, p] == j
                self.touching[i, k] = 1 if found else 0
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
                if ti.static(self.twisting_history):
                    tw = ti.cast(0, self.real)
                    if found:
                        tw = old.old_theta_tw[i, p]
                    self.theta_tw[i, k] = tw
