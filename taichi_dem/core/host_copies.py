"""Host copies of many fields: on the CPU through views of their memory, elsewhere in one
kernel launch per field tree and element type.

On the CPU (x64, arm64) the fields of a registered tree are copied by numpy through views
of their memory (:mod:`~taichi_dem.core.field_views`): no copy kernel is compiled for them.
The rest of this module is the copy for every other field, and for all of them off the CPU.

Taichi's ``field.from_numpy`` / ``to_numpy`` compile a kernel for every field
they touch (and a struct field's, one per member): some 40-60 ms each on first
use, and every new simulation has new fields. Here :func:`write` and
:func:`read` copy a set of fields through one flat array of their element type.

The copy kernel of a :class:`~taichi_dem.core.field_groups.FieldGroup`'s tree
holds every copyable field of the tree of that element type; which of them a
call copies, where in the flat array each goes, and the direction are the
kernel's run-time arguments. So reading or writing any subset of a tree, either
way, reuses one compiled kernel per element type: a simulation compiles about
one per tree, not one per set of fields and direction (building, checkpointing
and re-sorting a simulation touch a dozen such sets). Fields outside a group get
a kernel of their own per set. The copies are exact: the flat array has each
field's own element type.

0-d fields (step flags, a grid's geometry) have views on the CPU too:
:func:`write_through_views` writes them there, and says when it cannot, for the caller to
launch a kernel of its own instead (a host write of a 0-d field compiles one per field).
"""
import weakref

import numpy as np
import taichi as ti
from taichi.lang.matrix import MatrixField
from taichi.lang.struct import StructField
from taichi.lang.util import to_numpy_type

from . import field_views

MAX_FLAT = 2**31 - 1      # elements of one flat array: Taichi indexes arrays with i32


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
def _copy(layout: ti.template(), flat: ti.types.ndarray(), offsets: ti.types.ndarray(),
          cells: ti.types.ndarray(), into_fields: ti.i32):
    # one loop per shape (cells[g] of them: 0 where no field of that shape is copied), over
    # the fields of that shape; member k is copied where offsets[k] >= 0, and
    # flat[offsets[k] + cell * width + c] is component c of its row-major cell number ``cell``
    for g in ti.static(range(len(layout))):
        shape, members = ti.static(layout[g])
        for cell in range(cells[g]):
            index = _index(cell, shape)
            for field, k, width in ti.static(members):
                offset = offsets[k]
                if offset >= 0:
                    for c in ti.static(range(width)):
                        at = offset + cell * width + c
                        if into_fields != 0:
                            if ti.static(width == 1):
                                field[index] = flat[at]
                            else:
                                field[index][c] = flat[at]
                        else:
                            if ti.static(width == 1):
                                flat[at] = field[index]
                            else:
                                flat[at] = field[index][c]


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


def _copyable(field) -> bool:
    return len(field.shape) > 0 and (not isinstance(field, MatrixField) or field.ndim == 1)


def _viewable_0d(field) -> bool:
    return len(field.shape) == 0 and (not isinstance(field, MatrixField) or field.ndim == 1)


class _Table:
    """The fields of one element type that one copy kernel holds: its ``layout`` (per shape,
    its fields with their member number and width) and, per field (by id), ``(k, width,
    shape, cells)``; ``cells`` counts the field's elements."""

    def __init__(self, dtype, fields):
        self.dtype = dtype
        shapes, self.where = {}, {}
        for field in fields:
            width, shape = _width(field), tuple(field.shape)
            cells = int(np.prod(shape, dtype=np.int64)) * width
            k = len(self.where)
            shapes.setdefault(shape, []).append((field, k, width))
            self.where[id(field)] = (k, width, shape, cells)
        self.shapes = tuple(shapes)
        self.layout = tuple((shape, tuple(members)) for shape, members in shapes.items())

    def launches(self, leaves):
        """``(offsets, cells, size, placed)`` per launch that copies ``leaves`` (fields of
        this table, each once): a launch's fields fill at most :data:`MAX_FLAT` elements;
        ``placed``: per field, its offset in that launch's flat array."""
        out, offsets, placed, size = [], None, {}, 0
        for field in leaves:
            k, width, shape, count = self.where[id(field)]
            if count > MAX_FLAT:
                raise ValueError(f"a field of {count} elements is more than one copy can index ({MAX_FLAT})")
            if offsets is None or size + count > MAX_FLAT:
                if offsets is not None:
                    out.append(self._launch(offsets, size, placed))
                offsets, placed, size = np.full(len(self.where), -1, np.int32), {}, 0
            offsets[k] = size
            placed[id(field)] = size
            size += count
        if offsets is not None:
            out.append(self._launch(offsets, size, placed))
        return out

    def _launch(self, offsets, size, placed):
        cells = np.zeros(max(len(self.shapes), 1), np.int32)
        for g, (shape, members) in enumerate(self.layout):
            if any(offsets[k] >= 0 for _, k, _ in members):
                cells[g] = int(np.prod(shape, dtype=np.int64))
        return offsets, cells, size, placed


_TREES = {}       # id(field) -> (weak reference to the field, {dtype: _Table}) of a registered tree


def _dtype(field):
    return np.dtype(to_numpy_type(field.dtype))


def register_tree(fields):
    """Give the copyable fields of one field tree (struct fields by member) their tree's copy
    kernels, one per element type (:class:`~taichi_dem.core.field_groups.FieldGroup` calls
    this when it is finalised, and :func:`unregister_tree` when it is destroyed)."""
    members = [leaf for field in fields for leaf, _ in _members(field)]
    leaves = [leaf for leaf in members if _copyable(leaf)]
    by_type = {}
    for leaf in leaves:
        by_type.setdefault(_dtype(leaf), []).append(leaf)
    tables = {dtype: _Table(dtype, group) for dtype, group in by_type.items()}
    for leaf in leaves:
        _TREES[id(leaf)] = (weakref.ref(leaf), tables)
    if field_views.available():
        # the 0-d fields too, for write_through_views (the copy kernels take arrays only); first,
        # so that the look-up checks the layout at the last element of an array
        field_views.register([leaf for leaf in members if _viewable_0d(leaf)] + leaves)


def unregister_tree(fields):
    leaves = [leaf for field in fields for leaf, _ in _members(field)]
    field_views.forget(leaves)
    for leaf in leaves:
        _TREES.pop(id(leaf), None)


def _tables(leaves):
    """Per table, the distinct leaves it copies. The leaves of one element type that all lie in
    one registered tree go through that tree's table; any other set of one element type (loose
    fields, or fields of several trees, such as a mesh's arrays, each in a tree of its own) gets
    a table of its own, compiled once per set."""
    by_type = {}
    for leaf in leaves:
        by_type.setdefault(_dtype(leaf), {}).setdefault(id(leaf), leaf)
    out = []
    for dtype, members in by_type.items():
        members = list(members.values())
        tables = {id(entry[1][dtype]) if entry is not None and entry[0]() is leaf else None
                  for leaf in members for entry in [_TREES.get(id(leaf))]}
        if len(tables) == 1 and None not in tables:
            out.append((_TREES[id(members[0])][1][dtype], members))
        else:
            out.append((_Table(dtype, members), members))
    return out


def _write_view(leaf, values) -> bool:
    """Write ``values`` (cast to the field's type) through views of ``leaf``'s memory; False
    when there are none."""
    views = field_views.views(leaf)
    if views is None:
        return False
    if len(views) == 1:
        views[0][...] = values
    else:
        for c, view in enumerate(views):
            view[...] = values[..., c]
    return True


def _checked_values(pairs, width) -> list:
    """``(leaf, values)`` per leaf of ``pairs`` (a struct field's values: a dict by member name),
    each array's shape checked against its leaf's (``width(leaf)``: its components)."""
    out = []
    for field, given in pairs:
        for leaf, key in _members(field):
            array = np.asarray(given[key] if key is not None else given)
            n = width(leaf)
            expected = tuple(leaf.shape) + ((n,) if n > 1 else ())
            if array.shape != expected:
                raise ValueError(f"values for a field of shape {expected} have shape {array.shape}")
            out.append((leaf, array))
    return out


def write(pairs):
    """Copy each ``(field, values)`` of ``pairs`` into its field (a struct field's values: a
    dict by member name). Values are cast to the field's element type, as
    ``from_numpy`` does."""
    checked = _checked_values(pairs, _width)
    values = {id(leaf): array for leaf, array in checked}      # a field given twice: the last values
    leaves = [leaf for leaf, _ in checked]
    if field_views.available():
        ti.sync()            # no kernel still running on the memory the views write
        leaves = [leaf for leaf in {id(leaf): leaf for leaf in leaves}.values()
                  if not _write_view(leaf, values[id(leaf)])]
    for table, members in _tables(leaves):
        for offsets, cells, size, placed in table.launches(members):
            flat = np.zeros(size, table.dtype)
            for leaf in members:
                if id(leaf) in placed:
                    array = values[id(leaf)]
                    flat[placed[id(leaf)]:placed[id(leaf)] + array.size] = array.reshape(-1)
            _copy(table.layout, flat, offsets, cells, 1)


def write_through_views(pairs) -> bool:
    """Write each ``(field, values)`` of ``pairs`` (0-d fields too) straight into the fields'
    memory, when every one of them has views of it (the CPU: :mod:`field_views`), and return
    True; else write none of them and return False, for the caller to launch its kernel. Values
    are cast to the field's element type, as ``from_numpy`` does."""
    if not field_views.available():
        return False
    leaves = _checked_values(pairs, lambda leaf: leaf.n if isinstance(leaf, MatrixField) else 1)
    if any(field_views.views(leaf) is None for leaf, _ in leaves):
        return False
    ti.sync()                # no kernel still running on the memory the views write
    for leaf, array in leaves:
        _write_view(leaf, array)
    return True


def read(fields) -> list:
    """Numpy copies of ``fields`` (a struct field's: a dict by member name), in order; each
    its own array."""
    fields = list(fields)
    leaves = [(leaf, i, key) for i, field in enumerate(fields) for leaf, key in _members(field)]
    for leaf, _, _ in leaves:
        _width(leaf)
    arrays = {}
    if field_views.available():
        ti.sync()            # every kernel launched so far has written what the views read
    for leaf, _, _ in leaves:
        if id(leaf) not in arrays:
            views = field_views.views(leaf)
            if views is not None:
                arrays[id(leaf)] = views[0].copy() if len(views) == 1 else np.stack(views, axis=-1)
    for table, members in _tables(leaf for leaf, _, _ in leaves if id(leaf) not in arrays):
        for offsets, cells, size, placed in table.launches(members):
            flat = np.zeros(size, table.dtype)
            _copy(table.layout, flat, offsets, cells, 0)
            for leaf in members:
                if id(leaf) in placed:
                    _, width, shape, count = table.where[id(leaf)]
                    start = placed[id(leaf)]
                    arrays[id(leaf)] = flat[start:start + count].reshape(shape + ((width,) if width > 1 else ()))
    out = [{} if isinstance(f, StructField) else None for f in fields]
    given = set()
    for leaf, i, key in leaves:
        array = arrays[id(leaf)]
        if id(leaf) in given:
            array = array.copy()          # a field asked for twice: two arrays
        given.add(id(leaf))
        if key is None:
            out[i] = array
        else:
            out[i][key] = array
    return out
