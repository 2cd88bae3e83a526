"""The neighbour list of one simulation: the grid and the contact pool, rebuilt and grown.

``rebuild`` refills every grain's half list from the current positions,
carrying each surviving pair's history; when a grain needs more slots than the
pool has, a larger pool is allocated and the lists are built into it (nothing
is dropped). ``restore`` puts saved lists into the "previous build" buffers
first (a resumed run, a renumbering of the grains), so that the rebuild carries
their history. ``lists`` / ``renumbered`` read the lists back and renumber them.
"""
import numpy as np
import taichi as ti

from ..core import host_copies
from .grid import HashGrid
from .mesh_list import MIN_CAPACITY, MeshContactList, build_mesh_list
from .pool import ContactPool
from .grain_order import permute_pairs
from ..core.workers import WHOLE


@ti.data_oriented
class MeshLists:
    """The contact lists of the mesh walls, one per mesh (``items``); a new holder is made
    when one grows, so the kernels that take it as a template see the new fields."""

    def __init__(self, items):
        self.items = tuple(items)

    def destroy(self):
        for lst in self.items:
            lst.destroy()


class NeighbourList:
    """The hashed grid and the contact pool of ``state``'s grains."""

    def __init__(self, state, periodic, effects, cell_size: float, skin: float, capacity: int,
                 serial: bool, meshes=None, coef=None, mesh_capacities=(), slots: int | None = None):
        self.state = state
        self.effects = effects
        self.skin = skin
        self.grid = HashGrid(state.n, cell_size, skin, periodic, state.real, serial)
        self.pool = ContactPool(state.n, capacity, state.real, effects, slots)
        self.meshes = meshes
        self.coef = coef                 # the coefficient field (its dt turns the meshes)
        n_meshes = 0 if meshes is None else meshes.n
        # per mesh, the features a grain's list holds to start with (MeshWall.features_within)
        capacities = tuple(mesh_capacities) or (MIN_CAPACITY,) * n_meshes
        self.mesh_lists = MeshLists(MeshContactList(state.n, c, state.real, effects) for c in capacities)
        self.grid.write_geometry()       # after the pool's and the mesh lists' trees are declared
        self.rebuilds = 0
        # set by the engine for a CPU team: ``launch_rebuild(save_old)`` rebuilds the lists in a
        # launch of the step kernel, which holds the rebuild anyway (no rebuild kernel compiled
        # for it); False if they outgrew the pool
        self.launch_rebuild = None

    def destroy(self):
        self.pool.destroy()
        self.grid.destroy()
        self.mesh_lists.destroy()

    def rebuild(self, save_old: bool = True, in_launch: bool = True):
        """Rebuild the partner lists, growing the pool until every grain's list fits
        (``save_old``: save the lists and their history first, else carry the history of the
        lists in the "previous build" buffers). With ``in_launch``, a :attr:`launch_rebuild`
        does it when it is set; the pool is grown here if the lists outgrew it."""
        if in_launch and self.launch_rebuild is not None:
            if self.launch_rebuild(save_old):
                return
            save_old = False            # the lists to carry are in the "previous build" buffers
        source = self.pool          # holds the previous lists and their history
        # save_old is a run-time argument, so one kernel serves rebuilds, re-sorts and resumes
        needed = self.grid.build(self.state, source, source, int(save_old))
        while not self.pool.fits(needed):
            bigger = self.pool.grown(needed, int(self.pool.used[None]), self.effects)
            needed = self.grid.build(self.state, bigger, source, 0)
            if self.pool is not source:
                self.pool.destroy()
            self.pool = bigger
        if self.pool is not source:
            source.destroy()
        self._rebuild_mesh_lists(save_old)
        self.rebuilds += 1

    def _rebuild_mesh_lists(self, save_old: bool):
        """Each mesh's list, grown until every grain's features fit."""
        items = list(self.mesh_lists.items)
        grew = False
        for w, source in enumerate(items):
            needed = _build_mesh(w, self.state, self.meshes, self.coef, source, source, int(save_old), self.skin)
            lst = source
            while needed > lst.capacity:
                bigger = lst.grown(needed, self.effects)
                needed = _build_mesh(w, self.state, self.meshes, self.coef, bigger, source, 0, self.skin)
                if lst is not source:
                    lst.destroy()
                lst = bigger
            # a count past the capacity is only a bound (a feature not stored is counted again
            # by each face that lends it: a grain at a cap's centre, whose 64 faces share a
            # corner, counted 531 for 129), so a list grown from it is sized again from the
            # exact count
            if lst is not source and lst.oversized(needed, source):
                fitted = source.grown(needed, self.effects)
                needed = _build_mesh(w, self.state, self.meshes, self.coef, fitted, source, 0, self.skin)
                lst.destroy()
                lst = fitted
            if lst is not source:
                source.destroy()
                items[w] = lst
                grew = True
        if grew:
            self.mesh_lists = MeshLists(items)

    def restore(self, count: np.ndarray, partner: np.ndarray, history: dict, mesh_lists=()):
        """Rebuild from the current positions, carrying the history of the lists given:
        ``count`` (N,), ``partner`` (N, K), ``history`` name -> (N, K, ...) arrays;
        ``mesh_lists``: per mesh wall, ``(count, feature, history)`` alike."""
        items = list(self.mesh_lists.items)
        grew = False
        for w, (m_count, feature, m_history) in enumerate(mesh_lists):
            if feature.shape[1] > items[w].capacity:
                bigger = MeshContactList(self.state.n, feature.shape[1], self.state.real, self.effects)
                items[w].destroy()
                items[w] = bigger
                grew = True
            _put_old(items[w], m_count, feature, m_history, "old_feature")
        # a new holder only when a list was replaced: the step kernels take it as a template
        # argument, so a new one recompiles them (~1 s), as every re-sort of a mesh scene did
        if grew:
            self.mesh_lists = MeshLists(items)
        pool = self.pool
        k, total = partner.shape[1], int(np.sum(count))
        if k > pool.capacity or total > pool.slots:
            # with the growth's headroom: renumbered lists (a re-sort) may be a pair longer
            # than the pool's rows, and a pool grown to fit them exactly grew again soon after
            bigger = pool.grown(k, total, self.effects)
            pool.destroy()
            self.pool = pool = bigger
        pool.put_old(count, partner, history)
        self.rebuild(save_old=False)

    def lists(self) -> tuple:
        """``(count, partner, history)`` of the pool, as dense numpy arrays ((N,), (N, K),
        name -> (N, K, ...))."""
        pool = self.pool
        names = [h for h in ContactPool.HISTORIES if getattr(pool, h) is not None]
        return pool.dense_lists(names)

    def mesh_list_arrays(self) -> list:
        """Per mesh wall, ``(count, feature, history)`` of its contact list, as numpy arrays."""
        return [_read(lst, "feature") for lst in self.mesh_lists.items]

    def renumbered(self, perm: np.ndarray):
        """Rebuild after the grains were renumbered by ``perm`` (new index k held old
        ``perm[k]``; see :func:`taichi_dem.contacts.grain_order.permute_pairs`), histories carried."""
        count, partner, history = permute_pairs(*self.lists(), perm)
        meshes = [(c[perm], f[perm], {h: v[perm] for h, v in hist.items()})
                  for c, f, hist in self.mesh_list_arrays()]
        self.restore(count, partner, history, meshes)


def _read(holder, name: str) -> tuple:
    names = [h for h in ContactPool.HISTORIES if getattr(holder, h) is not None]
    fields = [holder.count, getattr(holder, name)] + [getattr(holder, h) for h in names]
    count, slots, *values = host_copies.read(fields)
    return count, slots, dict(zip(names, values))


def _put_old(holder, count, slots, history, name: str):
    """Saved lists into the "previous build" buffers of a mesh list (padded to its
    capacity), for the next rebuild to carry their history."""
    if not holder.has_history:
        return
    k = slots.shape[1]

    def padded(a):
        out = np.zeros((a.shape[0], holder.capacity) + a.shape[2:], dtype=a.dtype)
        out[:, :k] = a
        return out
    host_copies.write([(holder.old_count, count), (getattr(holder, name), padded(slots))]
                   + [(getattr(holder, f"old_{h}"), padded(values)) for h, values in history.items()])


@ti.kernel
def _build_mesh(w: ti.template(), state: ti.template(), meshes: ti.template(), coef: ti.template(),
                lst: ti.template(), old: ti.template(), save_old: ti.i32, skin: ti.f64) -> ti.i32:
    """Rebuild mesh ``w``'s list into ``lst`` (the mesh where the next launch starts);
    return the most features a grain needed."""
    lst.go[None] = 1
    lst.max_needed[None] = 0
    build_mesh_list(w, state, meshes, lst, old, save_old, skin, 0, coef[0].dt, lst.go, WHOLE, 0)
    return lst.max_needed[None]


@ti.kernel
def count_touching(state: ti.template(), pool: ti.template(), periodic: ti.template()) -> ti.i32:
    """Grain pairs in contact now (each pair once)."""
    total = 0
    for i in range(state.n):
        # count in a thread-local variable: an atomic (total += 1) inside the nested loop
        # would cut that loop short on Mesa's lavapipe (see contacts/grid.py, step 7)
        touching = 0
        for k in range(pool.count[i]):
            j = pool.partner[i, k]
            d = periodic.min_image(state.position[i] - state.position[j])
            reach = state.radius[i] + state.radius[j]
            if d.norm_sqr() < reach * reach:
                touching += 1
        total += touching
    return total
