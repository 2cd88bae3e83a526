"""Host copies of many fields in one kernel launch per element type.

Taichi's ``field.from_numpy`` / ``to_numpy`` compile a kernel for every field
they touch (and a struct field's, one per member): some 40-60 ms each on first
use, and every new simulation has new fields. Here :func:`write` and
:func:`read` copy a whole set of fields through one flat array of their element
type, with one kernel for the set, so building, checkpointing or re-sorting a
simulation compiles a handful of kernels, not dozens. The copies are exact: the
flat array has each field's own element type.
"""
import numpy as np
import taichi as ti
from taichi.lang.matrix import MatrixField
from taichi.lang.struct import StructField
from taichi.lang.util import to_numpy_type


@ti.func
def _index(cell, shape: ti.template()):
    """The index of row-major cell number ``cell`` in a field of ``shape`` (1-3 axes)."""
    index = ti.Vector.zero(ti.i32, ti.static(len(shape)))
    rest = cell
    for d in ti.static(range(len(shape) - 1, -1, -1)):
        index[d] = rest % shape[d]
        rest //= shape[d]
    return index


@ti.kernel
def _copy(layout: ti.template(), flat: ti.types.ndarray(), into_fields: ti.template()):
    # one loop per shape, over the fields of that shape; flat[offset + cell * width + c]
    # is component c of the field's row-major cell number ``cell``
    for g in ti.static(range(len(layout))):
        shape, members = ti.static(layout[g])
        for cell in range(ti.static(int(np.prod(shape, dtype=np.int64)))):
            index = _index(cell, shape)
            for field, offset, width in ti.static(members):
                if ti.static(width == 1 and into_fields):
                    field[index] = flat[offset + cell]
                elif ti.static(width == 1):
                    flat[offset + cell] = field[index]
                else:
                    for c in ti.static(range(width)):
                        if ti.static(into_fields):
                            field[index][c] = flat[offset + cell * width + c]
                        else:
                            flat[offset + cell * width + c] = field[index][c]


def _members(field):
    """``field`` as ``(field, key)`` leaves: a struct field's members, keyed by name."""
    if isinstance(field, StructField):
        return [(field.get_member_field(name), name) for name in field.keys]
    return [(field, None)]


def _width(field) -> int:
    if len(field.shape) == 0:
        raise TypeError("field_io copies fields of one or more axes (a 0-d field: field[None])")
    if isinstance(field, MatrixField):
        if field.ndim != 1:
            raise TypeError("field_io copies scalar and vector fields only")
        return field.n
    return 1


def _layouts(leaves):
    """Per element type: the kernel's layout (per shape, its fields with their offset in the
    flat array and their width), each field's ``(offset, width, shape)``, and the flat size."""
    by_type = {}
    for leaf in leaves:
        field = leaf[0]
        dtype = np.dtype(to_numpy_type(field.dtype))
        shapes, where, size = by_type.setdefault(dtype, ({}, {}, [0]))
        if id(field) in where:
            continue
        width, shape = _width(field), tuple(field.shape)
        shapes.setdefault(shape, []).append((field, size[0], width))
        where[id(field)] = (size[0], width, shape)
        size[0] += int(np.prod(shape, dtype=np.int64)) * width
    return {dtype: (tuple((shape, tuple(members)) for shape, members in shapes.items()), where, size[0])
            for dtype, (shapes, where, size) in by_type.items()}


def write(pairs):
    """Copy each ``(field, values)`` of ``pairs`` into its field (a struct field's values: a
    dict by member name). Values are cast to the field's element type, as
    ``from_numpy`` does."""
    leaves = []
    for field, values in pairs:
        for leaf, key in _members(field):
            array = np.asarray(values[key] if key is not None else values)
            expected = tuple(leaf.shape) + ((_width(leaf),) if _width(leaf) > 1 else ())
            if array.shape != expected:
                raise ValueError(f"values for a field of shape {expected} have shape {array.shape}")
            leaves.append((leaf, array))
    for dtype, (layout, where, size) in _layouts(leaves).items():
        flat = np.zeros(size, dtype)
        for leaf, array in leaves:
            if id(leaf) in where:
                offset, _, _ = where[id(leaf)]
                flat[offset:offset + array.size] = array.reshape(-1)
        _copy(layout, flat, True)


def read(fields) -> list:
    """Numpy copies of ``fields`` (a struct field's: a dict by member name), in order."""
    fields = list(fields)
    leaves = [(leaf, i, key) for i, field in enumerate(fields) for leaf, key in _members(field)]
    flats = {}
    for dtype, (layout, where, size) in _layouts(leaves).items():
        flat = np.zeros(size, dtype)
        _copy(layout, flat, False)
        flats[dtype] = (where, flat)
    out = [{} if isinstance(f, StructField) else None for f in fields]
    for leaf, i, key in leaves:
        where, flat = flats[np.dtype(to_numpy_type(leaf.dtype))]
        offset, width, shape = where[id(leaf)]
        count = int(np.prod(shape, dtype=np.int64)) * width
        array = flat[offset:offset + count].reshape(shape + ((width,) if width > 1 else ()))
        if key is None:
            out[i] = array
        else:
            out[i][key] = array
    return out
