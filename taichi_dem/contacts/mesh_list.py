"""The sparse grain-mesh contact list of one mesh wall: per grain, the mesh's features
within reach, with their contact histories.

Slot ``(i, k)``, ``k < count[i]``, holds a feature (face, edge or vertex:
:mod:`taichi_dem.walls.mesh_topology`) within ``R_i + skin`` of grain i when the list
was built, sorted by feature. The features are found through the mesh's grid of
triangles (cells sized from the grains): the cells that meet the cube of half
side ``R_i + skin`` about the grain (2 or 3 a side) name the triangles near it,
and each triangle within reach lends its face, edges and corners that are within
reach, each once. Features farther than
``R_i + skin`` cannot touch the grain before it has moved ``skin`` relative to
the mesh (the distance to a feature changes no faster than the grain moves),
so a grain that has moved that far in the mesh's frame asks for a rebuild. Each slot
also keeps the feature's distance at the build (``gap``): a step tests only the
features that the grain may touch since (``forces.mesh_loads``).

History per slot (``xi_t``, ``theta_r``, ``theta_tw``, as the grain pairs have),
carried to the new slot of the same feature by each rebuild; the list grows as
the contact pool does when a grain has more features than ``capacity``.
"""
import math

import taichi as ti

from ..core.field_groups import FieldGroup
from ..core.loop_exits import no_index
from ..walls.mesh_fields import N_FEATURES_PER_FACE
from .pool import ContactPool, may_save, save_flag

MIN_CAPACITY = 8          # features a grain's list holds at least


@ti.data_oriented
class MeshContactList:
    """Per grain, up to ``capacity`` features of one mesh, with their contact histories."""

    HISTORIES = ContactPool.HISTORIES      # as the laws declare them

    def __init__(self, n: int, capacity: int, real, effects):
        self.n = n
        self.capacity = capacity
        self.real = real
        self.tangential = effects.tangential
        self.rolling_history = effects.rolling_history
        self.twisting_history = effects.twisting_history
        self.has_history = self.tangential or self.rolling_history or self.twisting_history
        g = self._group = FieldGroup()
        shape = (n, capacity)
        self.count = g.scalar(ti.i32, (n,))
        self.feature = g.scalar(ti.i32, shape)                     # feature id, ascending
        self.gap = g.scalar(real, shape)                           # its distance from the centre at the build [m]
        self.at_build = g.vector(real, (n,))                       # grain centre in the mesh's frame at the build [m]
        self.xi_t = g.vector(real, shape) if self.tangential else None           # [m]
        self.theta_r = g.vector(real, shape) if self.rolling_history else None   # [rad]
        self.theta_tw = g.scalar(real, shape) if self.twisting_history else None  # [rad]
        if self.has_history:
            # this step's test of each slot, found once for the hand-over and the loads:
            # (n_x, n_y, n_z, delta), the unit normal in the mesh's frame and the overlap [m]
            # (<= 0: not touching)
            self.touch_now = g.vector(real, shape, n=4)
            self.old_count = g.scalar(ti.i32, (n,))
            self.old_feature = g.scalar(ti.i32, shape)
            self.old_xi_t = g.vector(real, shape) if self.tangential else None
            self.old_theta_r = g.vector(real, shape) if self.rolling_history else None
            self.old_theta_tw = g.scalar(real, shape) if self.twisting_history else None
        self.kept = tuple(h for h in self.HISTORIES if getattr(self, h) is not None)   # histories on
        self.max_needed = g.scalar(ti.i32)
        self.go = g.scalar(ti.i32)                                 # 1: this launch rebuilds
        g.finalize()

    @staticmethod
    def capacity_for(needed: int) -> int:
        """The capacity that holds ``needed`` features per grain with x1.25 headroom (a
        multiple of 4, at least ``MIN_CAPACITY``)."""
        return max(MIN_CAPACITY, int(math.ceil(needed * 1.25 / 4.0)) * 4)

    def grown_capacity(self, needed: int) -> int:
        """The capacity of a list grown from this one for ``needed`` features per grain."""
        return max(self.capacity + 4, self.capacity_for(needed))

    def grown(self, needed: int, effects):
        """A larger list for ``needed`` features per grain."""
        return MeshContactList(self.n, self.grown_capacity(needed), self.real, effects)

    def oversized(self, needed: int, source) -> bool:
        """True when this list, grown from ``source``, is larger than ``source.grown`` would
        make it for ``needed`` (a count that fits, so exact)."""
        return self.capacity > source.grown_capacity(needed)

    def destroy(self):
        self._group.destroy()

    @ti.func
    def save_lists(self, i):
        if ti.static(self.has_history):
            c = self.count[i]
            self.old_count[i] = c
            for k in range(c):
                f = self.feature[i, k]
                if no_index(f):     # never: a second exit keeps LLVM from unrolling (loop_exits)
                    break
                self.old_feature[i, k] = f
                for name in ti.static(self.kept):
                    ti.static(getattr(self, "old_" + name))[i, k] = ti.static(getattr(self, name))[i, k]

    @ti.func
    def carry_history(self, i, old: ti.template()):
        """Each slot's history from the same feature in ``old``'s saved list (zero if new)."""
        if ti.static(self.has_history):
            p = 0
            old_n = old.old_count[i]
            for k in range(self.count[i]):
                f = self.feature[i, k]
                if no_index(f):     # never: a second exit keeps LLVM from unrolling (loop_exits)
                    break
                while p < old_n and old.old_feature[i, p] < f:
                    p += 1
                found = p < old_n and old.old_feature[i, p] == f
                for name in ti.static(self.kept):
                    here = ti.static(getattr(self, name))
                    value = here[i, k] * 0
                    if found:
                        value = ti.static(getattr(old, "old_" + name))[i, p]
                    here[i, k] = value

    @ti.func
    def add(self, i, found, feature, gap):
        """Put ``feature``, ``gap`` [m] from the grain, in grain i's list unless it is there;
        return the new count."""
        seen = False
        for k in range(ti.min(found, self.capacity)):
            f = self.feature[i, k]
            if no_index(f):         # never: a second exit keeps LLVM from unrolling (loop_exits)
                break
            if f == feature:
                seen = True
        if not seen:
            if found < self.capacity:
                self.feature[i, found] = feature
                self.gap[i, found] = gap
            found += 1
        return found

    @ti.func
    def add_face(self, i, found, f, c, reach, mesh: ti.template()):
        """Grain i's list with face ``f``'s features within ``reach`` of ``c`` added."""
        h = mesh.face_height(f, c)
        if h * h < reach * reach:                # the plane first: most faces met are beyond it
            d = mesh.face_distance(f, c)
            if d < reach:
                listed = found
                found = self.add(i, found, f, d)
                # a face met again (in another cell of the grain's) lent its edges and corners
                # the first time: only a face new to the list lends them
                if found > listed:
                    for m in range(1, N_FEATURES_PER_FACE):
                        feature = mesh.feature_of_face(f, m)
                        gap = mesh.feature_distance(feature, c)
                        if gap < reach:
                            found = self.add(i, found, feature, gap)
        return found

    @ti.func
    def build_row(self, i, c, reach, mesh: ti.template(), old: ti.template(), save_old: ti.template()):
        """Grain i's list from its centre ``c`` in the mesh's frame and ``reach = R_i + skin``."""
        if ti.static(may_save(save_old)):           # True, or a run-time 0 / 1 (HashGrid.build_lists)
            if save_flag(save_old) != 0:
                self.save_lists(i)
        self.at_build[i] = c
        # the cells that meet the cube of half side ``reach`` about the grain (2 or 3 a side,
        # since reach < cell: a face within reach has a point there), then the faces too large
        # for the grid
        lo = mesh.cell_of(c - reach)
        span = mesh.cell_of(c + reach) - lo + 1
        n_cells = span[0] * span[1] * span[2]
        found = 0
        for o in range(n_cells + ti.static(mesh.n_large)):
            if o < n_cells:
                nc = lo + ti.Vector([o % span[0], (o // span[0]) % span[1], o // (span[0] * span[1])])
                b = mesh.hash(nc)
                for q in range(mesh.bucket_start[b], mesh.bucket_start[b + 1]):
                    if no_index(mesh.entry_face[q]):    # never: keeps LLVM from unrolling (loop_exits)
                        break
                    cq = mesh.entry_cell[q]
                    if cq[0] == nc[0] and cq[1] == nc[1] and cq[2] == nc[2]:
                        found = self.add_face(i, found, mesh.entry_face[q], c, reach, mesh)
            else:
                found = self.add_face(i, found, mesh.large_face[o - n_cells], c, reach, mesh)
        ti.atomic_max(self.max_needed[None], found)
        kept = ti.min(found, self.capacity)
        self.count[i] = kept
        for k in range(1, kept):             # insertion sort, ascending
            v = self.feature[i, k]
            if no_index(v):         # never: a second exit keeps LLVM from unrolling (loop_exits)
                break
            v_gap = self.gap[i, k]
            m = k - 1
            while m >= 0 and self.feature[i, m] > v:
                self.feature[i, m + 1] = self.feature[i, m]
                self.gap[i, m + 1] = self.gap[i, m]
                m -= 1
            self.feature[i, m + 1] = v
            self.gap[i, m + 1] = v_gap
        self.carry_history(i, old)


@ti.func
def build_mesh_list(w: ti.template(), state: ti.template(), meshes: ti.template(), lst: ti.template(),
                    old: ti.template(), save_old: ti.template(), skin, step, dt, go: ti.template(),
                    plan: ti.template(), worker):
    """Rebuild mesh ``w``'s list ``lst`` for every grain (``old``: the previous lists), with
    the mesh where it is ``step`` steps into the launch; a no-op unless ``go`` is 1.
    ``plan`` and ``worker`` run the loop as in ``HashGrid.build_lists``; ``lst.max_needed``
    must be zeroed before."""
    cos_t, sin_t = meshes.turn(w, step, dt)
    lo, hi = plan.span(worker, state.n)
    for i in range(lo, hi):
        if go[None] == 1:
            c = meshes.to_mesh(w, state.position[i], cos_t, sin_t)
            lst.build_row(i, c, state.radius[i] + skin, meshes.meshes[w], old, save_old)
    plan.sync(worker)
