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
        raise TypeError("host_copies copies fields of one or more axes (a 0-d field: field[None])")
    if isinstance(field, MatrixField):
        if field.ndim != 1:
            raise TypeError("host_copies copies scalar and vector fields only")
        return field.n
    return 1


MAX_FLAT = 2**31 - 1      # elements of one flat array: Taichi indexes arrays with i32


def _layouts(leaves):
    """The flat arrays a copy of ``leaves`` needs: per array, its element type, the kernel's
    layout (per shape, its fields with their offset in the array and their width) and its
    size; and per field (by id), ``(array number, offset, width, shape)``. A field type's
    fields share one array while they fit in :data:`MAX_FLAT` elements."""
    flats, where, open_flat = [], {}, {}
    for leaf in leaves:
        field = leaf[0]
        if id(field) in where:
            continue
        dtype = np.dtype(to_numpy_type(field.dtype))
        width, shape = _width(field), tuple(field.shape)
        cells = int(np.prod(shape, dtype=np.int64)) * width
        if cells > MAX_FLAT:
            raise ValueError(f"a field of {cells} elements is more than one copy can index ({MAX_FLAT})")
        k = open_flat.get(dtype)
        if k is None or flats[k][2] + cells > MAX_FLAT:
            k = open_flat[dtype] = len(flats)
            flats.append((dtype, {}, 0))
        _, shapes, size = flats[k]
        shapes.setdefault(shape, []).append((field, size, width))
        where[id(field)] = (k, size, width, shape)
        flats[k] = (dtype, shapes, size + cells)
    layouts = [(dtype, tuple((shape, tuple(members)) for shape, members in shapes.items()), size)
               for dtype, shapes, size in flats]
    return layouts, where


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
    layouts, where = _layouts(leaves)
    flats = [np.zeros(size, dtype) for dtype, _, size in layouts]
    for leaf, array in leaves:
        k, offset, _, _ = where[id(leaf)]
        flats[k][offset:offset + array.size] = array.reshape(-1)
    for (_, layout, _), flat in zip(layouts, flats):
        _copy(layout, flat, True)


def read(fields) -> list:
    """Numpy copies of ``fields`` (a struct field's: a dict by member name), in order; each
    its own array."""
    fields = list(fields)
    leaves = [(leaf, i, key) for i, field in enumerate(fields) for leaf, key in _members(field)]
    layouts, where = _layouts(leaves)
    flats = []
    for dtype, layout, size in layouts:
        flats.append(np.zeros(size, dtype))
        _copy(layout, flats[-1], False)
    out = [{} if isinstance(f, StructField) else None for f in fields]
    given = set()
    for leaf, i, key in leaves:
        k, offset, width, shape = where[id(leaf)]
        count = int(np.prod(shape, dtype=np.int64)) * width
        array = flats[k][offset:offset + count].reshape(shape + ((width,) if width > 1 else ()))
        if id(leaf) in given:
            array = array.copy()          # a field asked for twice: two arrays
        given.add(id(leaf))
        if key is None:
            out[i] = array
        else:
            out[i][key] = array
    return out
