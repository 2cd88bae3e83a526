"""Groups of Taichi fields allocated together and freed together.

Every simulation (and every contact pool, which is re-allocated when it
grows) owns one group, so that building several simulations in one process,
or growing a pool, does not leak the memory of the old fields.
"""
from __future__ import annotations

import math

import numpy as np
import taichi as ti
from taichi.lang.util import to_numpy_type

from . import host_copies

_AXES = {1: ti.i, 2: ti.ij, 3: ti.ijk}


class FieldGroup:
    """Fields declared one by one, then materialised with :meth:`finalize`."""

    def __init__(self):
        self._builder = ti.FieldsBuilder()
        self._tree = None
        self._fields = []
        self._copied_with = [self]      # the groups whose fields share this one's copy kernels
        self.nbytes = 0        # memory of the fields declared [bytes]

    def _place(self, field, shape, dtypes):
        shape = tuple(max(int(s), 1) for s in shape)
        self.nbytes += math.prod(shape) * sum(np.dtype(to_numpy_type(t)).itemsize for t in dtypes)
        if shape:
            self._builder.dense(_AXES[len(shape)], shape).place(field)
        else:
            self._builder.place(field)
        self._fields.append(field)
        return field

    def scalar(self, dtype, shape=()):
        """A scalar field of ``dtype`` and ``shape`` (empty dimensions become 1)."""
        return self._place(ti.field(dtype), shape, [dtype])

    def vector(self, dtype, shape=(), n=3):
        """A field of ``n``-vectors."""
        return self._place(ti.Vector.field(n, dtype), shape, [dtype] * n)

    def struct(self, members: dict, shape=()):
        """A struct field with the given members."""
        return self._place(ti.Struct.field(members), shape, _member_types(members))

    def finalize(self):
        self._tree = self._builder.finalize()
        host_copies.register_tree(self._fields)     # one copy kernel per element type of the tree
        return self

    def destroy(self):
        if self._tree is not None:
            host_copies.unregister_tree(self._fields)
            self._tree.destroy()
            self._tree = None
            others = [g for g in self._copied_with if g is not self]
            self._copied_with = [self]
            share_copy_kernels(others)          # the others' fields: no kernel of a freed field


def share_copy_kernels(groups):
    """One copy kernel per element type for the fields of all ``groups`` (finalised, each its
    own tree), not one per group: each kernel, however small, takes 0.1-0.2 s to compile, and
    a simulation's small trees (its coefficients, its walls' parameters) are written together."""
    groups = [g for g in groups if g is not None and g._tree is not None]
    for g in groups:
        g._copied_with = groups
    if groups:
        host_copies.register_tree([f for g in groups for f in g._fields])



def _member_types(members: dict) -> list:
    """The scalar element types of a struct's members (vectors and matrices by element)."""
    types = []
    for t in members.values():
        shape = getattr(t, "get_shape", lambda: ())() or ()
        types += [getattr(t, "dtype", t)] * math.prod(shape)
    return types
