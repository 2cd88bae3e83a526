"""Numpy views of the fields' memory on the CPU: host copies with no copy kernel.

On the CPU (x64, arm64) a field tree lives in the process's memory. Where each of its
fields lies follows from the tree's layout, which Taichi's SNodes state: a field's dense
node is a block of cells at a byte offset in the tree's root, the cells row-major, and each
component at a byte offset in its cell. One small kernel finds where the roots of the trees
registered since the last look-up start (Taichi's ``get_addr``, two addresses a tree: its
first field's first element, and its last field's last element, which checks the layout),
for all those trees in one launch. After that, a copy into or out of any of their fields is
numpy writing or reading through a view of that memory: no kernel is compiled for a field,
a set of fields or a direction. :mod:`~taichi_dem.core.host_copies` copies through its
kernels the fields this module has no view of (off the CPU, outside a registered tree, or a
tree laid out otherwise).

The views are made for one copy and dropped: a field's memory lives as long as its tree
(:func:`forget` when the tree is destroyed), and a read hands out copies.
"""
import ctypes
import math
import weakref

import numpy as np
import taichi as ti
from taichi._lib import core as _ti_core
from taichi.lang.matrix import MatrixField
from taichi.lang.util import to_numpy_type

# entries hold weak references to the leaves and to the Taichi runtime they were made in (a
# new ``ti.init`` starts a new one, whose trees are not the old ones)
_PENDING = []     # (runtime, [leaf]) per tree registered and not looked up yet
_PLACES = {}      # id(leaf) -> (leaf, runtime, per component (address, strides in bytes))


def _runtime():
    return ti.lang.impl.get_runtime()


def available() -> bool:
    """Whether the fields live in this process's memory (the CPU backends)."""
    return ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)


def register(leaves):
    """The scalar and vector fields (struct fields by member), of one or more axes, of a tree
    just finalised."""
    if leaves:
        _PENDING.append((weakref.ref(_runtime()), [weakref.ref(leaf) for leaf in leaves]))


def forget(leaves):
    """Before their tree is destroyed: no view of them again."""
    gone = {id(leaf) for leaf in leaves}
    for key in gone:
        _PLACES.pop(key, None)
    _PENDING[:] = [(runtime, refs) for runtime, refs in _PENDING
                   if not any(id(ref()) in gone for ref in refs)]


def _components(leaf):
    return [leaf.get_scalar_field(c) for c in range(leaf.n)] if isinstance(leaf, MatrixField) else [leaf]


def _layout(component):
    """``(offset of its first element from the root [bytes], strides [bytes])`` of a field
    placed in a dense node under its tree's root, else None."""
    place = component.snode.ptr
    dense = place.parent
    if dense is None or dense.type != _ti_core.SNodeType.dense or dense.parent is None \
            or dense.parent.type != _ti_core.SNodeType.root:
        return None
    shape = tuple(component.shape)
    strides = tuple(dense.cell_size_bytes * math.prod(shape[a + 1:]) for a in range(len(shape)))
    return dense.offset_bytes_in_parent_cell + place.offset_bytes_in_parent_cell, strides


@ti.kernel
def _addresses(ends: ti.template(), out: ti.types.ndarray()):
    # per tree k, (its first field, first index, last field, last index): their addresses
    for k in ti.static(range(len(ends))):
        first, first_index, last, last_index = ti.static(ends[k])
        out[k, 0] = ti.get_addr(first, first_index)
        out[k, 1] = ti.get_addr(last, last_index)


def _look_up():
    """Where the fields of every pending tree lie (one launch for all of them)."""
    runtime = _runtime()
    trees = []
    for owner, refs in _PENDING:
        leaves = [ref() for ref in refs]
        if owner() is not runtime or any(leaf is None for leaf in leaves):
            continue
        layouts = [[_layout(c) for c in _components(leaf)] for leaf in leaves]
        if all(lay is not None for per_leaf in layouts for lay in per_leaf):
            trees.append((leaves, layouts))
    _PENDING.clear()
    if not trees:
        return
    ends = []
    for leaves, _ in trees:
        first, last = _components(leaves[0])[0], _components(leaves[-1])[-1]
        ends.append((first, (0,) * len(first.shape), last, tuple(n - 1 for n in last.shape)))
    out = np.zeros((len(ends), 2), np.uint64)
    _addresses(tuple(ends), out)
    owner = weakref.ref(runtime)
    for (leaves, layouts), (first_at, last_at) in zip(trees, out):
        root = int(first_at) - layouts[0][0][0]
        offset, strides = layouts[-1][-1]
        last_shape = tuple(leaves[-1].shape)
        if root + offset + sum((n - 1) * s for n, s in zip(last_shape, strides)) != int(last_at):
            continue            # not laid out as read: these fields are copied by kernels
        for leaf, per_leaf in zip(leaves, layouts):
            _PLACES[id(leaf)] = (weakref.ref(leaf), owner, [(root + o, s) for o, s in per_leaf])


def views(leaf):
    """Per component of ``leaf``, a numpy view of its memory (shape: the field's), or None
    when this module has none (``leaf`` not registered, its tree destroyed or laid out
    otherwise)."""
    if _PENDING:
        _look_up()
    entry = _PLACES.get(id(leaf))
    if entry is None or entry[0]() is not leaf or entry[1]() is not _runtime():
        return None
    dtype = np.dtype(to_numpy_type(leaf.dtype))
    shape = tuple(leaf.shape)
    out = []
    for base, strides in entry[2]:
        size = sum((n - 1) * s for n, s in zip(shape, strides)) + dtype.itemsize
        memory = (ctypes.c_char * size).from_address(base)
        out.append(np.ndarray(shape, dtype, buffer=memory, strides=strides))
    return out
