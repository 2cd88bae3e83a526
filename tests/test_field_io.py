"""Host copies of many fields at once (taichi_dem.core.host_copies): exact, in each field's own
type, through views of the fields' memory on the CPU (taichi_dem.core.field_views) and through
copy kernels elsewhere."""
import numpy as np
import pytest
import taichi as ti

import taichi_dem as td
from taichi_dem.core import field_views, host_copies
from taichi_dem.core.field_groups import FieldGroup, share_copy_kernels


@pytest.fixture
def kernel_copies(monkeypatch):
    """Copies through the copy kernels, as off the CPU: no field has a view."""
    monkeypatch.setattr(field_views, "views", lambda leaf: None)


@pytest.fixture(params=["views", "kernels"])
def fields(request, monkeypatch):
    if request.param == "kernels":
        request.getfixturevalue("kernel_copies")
    group = FieldGroup()
    made = {
        "f64": group.scalar(ti.f64, (7,)),
        "f32 vectors": group.vector(ti.f32, (7,)),
        "i32 rows": group.scalar(ti.i32, (3, 5)),
        "f64 vector rows": group.vector(ti.f64, (3, 5)),
        "0-d": group.scalar(ti.i32),
        "struct": group.struct({"point": ti.types.vector(3, ti.f64), "radius": ti.f32}, (2,)),
    }
    group.finalize()
    # Taichi lays out new vector fields at the next kernel compile: compile one before a test
    # can fail without one, or the destroyed tree would be laid out later
    host_copies.read([made["f32 vectors"]])
    yield made
    group.destroy()


def _values(rng):
    return {
        "f64": rng.normal(size=7),
        "f32 vectors": rng.normal(size=(7, 3)),
        "i32 rows": rng.integers(-2**31, 2**31 - 1, (3, 5)),
        "f64 vector rows": rng.normal(size=(3, 5, 3)) * 1e-300,
        "struct": {"point": rng.normal(size=(2, 3)), "radius": rng.normal(size=2)},
    }


def test_write_then_read_gives_every_value_back_to_the_bit_in_the_fields_type(fields):
    values = _values(np.random.default_rng(3))
    host_copies.write((fields[k], v) for k, v in values.items())
    back = dict(zip(values, host_copies.read(fields[k] for k in values)))
    # what Taichi's own per-field copies hold: numpy's cast to the field's type
    assert np.array_equal(fields["f64"].to_numpy(), values["f64"])
    assert np.array_equal(fields["f32 vectors"].to_numpy(), values["f32 vectors"].astype(np.float32))
    assert np.array_equal(fields["i32 rows"].to_numpy(), values["i32 rows"])
    assert np.array_equal(fields["f64 vector rows"].to_numpy(), values["f64 vector rows"])
    assert np.array_equal(fields["struct"].to_numpy()["radius"], values["struct"]["radius"].astype(np.float32))
    # and the batched read returns the same, typed as the fields
    for name in ("f64", "f32 vectors", "i32 rows", "f64 vector rows"):
        expected = fields[name].to_numpy()
        assert back[name].dtype == expected.dtype and np.array_equal(back[name], expected)
    assert np.array_equal(back["struct"]["point"], values["struct"]["point"])


def test_a_second_write_replaces_only_the_fields_it_names(fields):
    rng = np.random.default_rng(4)
    first = _values(rng)
    host_copies.write((fields[k], v) for k, v in first.items())
    host_copies.write([(fields["f64"], np.arange(7.0))])
    assert np.array_equal(fields["f64"].to_numpy(), np.arange(7.0))
    assert np.array_equal(fields["i32 rows"].to_numpy(), first["i32 rows"])


def test_values_of_the_wrong_shape_and_0d_fields_are_refused(fields):
    with pytest.raises(ValueError, match=r"shape \(7, 3\).*\(7,\)"):
        host_copies.write([(fields["f32 vectors"], np.zeros(7))])
    with pytest.raises(TypeError, match="0-d"):
        host_copies.read([fields["0-d"]])


def test_a_field_read_twice_gives_two_arrays(fields):
    host_copies.write([(fields["f64"], np.arange(7.0))])
    first, second = host_copies.read([fields["f64"], fields["f64"]])
    first[0] = 99.0
    assert second[0] == 0.0


def _launches(monkeypatch):
    """The ``(layout, flat)`` of every copy launch from here on."""
    calls, copy = [], host_copies._copy

    def spy(layout, flat, offsets, cells, into_fields):
        calls.append((layout, flat))
        copy(layout, flat, offsets, cells, into_fields)
    monkeypatch.setattr(host_copies, "_copy", spy)
    return calls


def test_fields_that_overfill_one_flat_array_go_to_a_second(kernel_copies, fields, monkeypatch):
    monkeypatch.setattr(host_copies, "MAX_FLAT", 50)        # 7 + 45 f64 values need two arrays
    pair = [fields["f64"], fields["f64 vector rows"]]
    calls = _launches(monkeypatch)
    rows = np.arange(45.0).reshape(3, 5, 3)
    host_copies.write([(pair[0], np.arange(7.0)), (pair[1], rows)])
    assert [flat.size for _, flat in calls] == [7, 45]
    f64, back = host_copies.read(pair)
    assert np.array_equal(f64, np.arange(7.0)) and np.array_equal(back, rows)
    monkeypatch.setattr(host_copies, "MAX_FLAT", 40)        # one field past what an array indexes
    with pytest.raises(ValueError, match="45 elements"):
        host_copies.read([pair[1]])


def test_any_subset_of_a_group_either_way_goes_through_one_kernel_per_element_type(kernel_copies, fields,
                                                                                    monkeypatch):
    """A group's copy kernel of an element type holds all its fields of that type (the struct's
    members included), whichever a call copies and in either direction: one compile each."""
    calls = _launches(monkeypatch)
    host_copies.write([(fields["f64"], np.arange(7.0))])
    host_copies.read([fields["f64 vector rows"], fields["struct"]])
    host_copies.write([(fields["struct"], {"point": np.ones((2, 3)), "radius": np.ones(2)}),
                       (fields["i32 rows"], np.ones((3, 5)))])
    layouts = {}
    for layout, flat in calls:
        layouts.setdefault(flat.dtype, set()).add(id(layout))
    assert {dtype: len(ids) for dtype, ids in layouts.items()} == {
        np.dtype(np.float64): 1, np.dtype(np.float32): 1, np.dtype(np.int32): 1}
    f64_layout = next(layout for layout, flat in calls if flat.dtype == np.float64)
    held = {id(field) for _, members in f64_layout for field, _, _ in members}
    expected = {id(fields["f64"]), id(fields["f64 vector rows"]), id(fields["struct"].get_member_field("point"))}
    assert held == expected
    # what each call copied, and nothing else
    assert np.array_equal(fields["f64"].to_numpy(), np.arange(7.0))
    assert np.array_equal(fields["f64 vector rows"].to_numpy(), np.zeros((3, 5, 3)))
    assert np.array_equal(fields["struct"].to_numpy()["point"], np.ones((2, 3)))


def test_fields_of_several_groups_in_one_call_share_one_kernel_per_element_type(kernel_copies, monkeypatch):
    """Single-field groups (a mesh's arrays are kept so) written in one call: one launch per
    element type, every field its own values."""
    groups, made = [], []
    for dtype, n in ((ti.f64, 3), (ti.i32, 4), (ti.f64, 5), (ti.i32, 2)):
        group = FieldGroup()
        made.append(group.scalar(dtype, (n,)))
        group.finalize()
        groups.append(group)
    calls = _launches(monkeypatch)
    values = [np.arange(f.shape[0]) + 10 * k for k, f in enumerate(made)]
    host_copies.write(zip(made, values))
    assert sorted(flat.dtype.name for _, flat in calls) == ["float64", "int32"]
    for field, expected in zip(made, values):
        assert np.array_equal(field.to_numpy(), expected)
    for group in groups:
        group.destroy()


def test_groups_that_share_their_copy_kernels_copy_through_one_and_part_when_one_is_freed(kernel_copies,
                                                                                           monkeypatch):
    """share_copy_kernels (a simulation's coefficients and wall parameters, each in a tree of its
    own): either group alone, or both, copy through one kernel per element type; once one group
    is destroyed the other's copies no longer hold its freed fields, and still give every value."""
    groups, made = [], []
    for n in (2, 3):
        group = FieldGroup()
        made.append(group.struct({"a": ti.f64, "b": ti.types.vector(3, ti.f64)}, (n,)))
        group.finalize()
        groups.append(group)
    share_copy_kernels(groups)
    calls = _launches(monkeypatch)
    first = {"a": np.arange(2.0), "b": np.arange(6.0).reshape(2, 3)}
    second = {"a": -np.arange(3.0), "b": -np.arange(9.0).reshape(3, 3)}
    host_copies.write([(made[0], first)])
    host_copies.write([(made[1], second)])
    host_copies.read(made)
    assert len({id(layout) for layout, _ in calls}) == 1
    held = {id(field) for _, members in calls[0][0] for field, _, _ in members}
    assert held == {id(made[k].get_member_field(m)) for k in (0, 1) for m in ("a", "b")}
    groups[0].destroy()
    calls.clear()
    (back,) = host_copies.read([made[1]])
    held = {id(field) for _, members in calls[0][0] for field, _, _ in members}
    assert held == {id(made[1].get_member_field(m)) for m in ("a", "b")}
    assert np.array_equal(back["a"], second["a"]) and np.array_equal(back["b"], second["b"])
    groups[1].destroy()


def _spy(monkeypatch, module, name):
    """The calls of ``module.name`` from here on (it still runs)."""
    calls, real = [], getattr(module, name)

    def spy(*args):
        calls.append(args)
        return real(*args)
    monkeypatch.setattr(module, name, spy)
    return calls


def _groups(n):
    groups, made = [], []
    for k in range(n):
        group = FieldGroup()
        made.append((group.scalar(ti.i32, (3 + k,)), group.vector(ti.f64, (2, 4)),
                     group.struct({"a": ti.f32, "b": ti.types.vector(2, ti.f64)}, (5,))))
        group.scalar(ti.f64)        # a 0-d field too (it has a view, and the copies skip it)
        group.finalize()
        groups.append(group)
    return groups, made


def _some_values(k):
    return (np.arange(3 + k) - 7 * k, np.arange(24.0).reshape(2, 4, 3) / (k + 3),
            {"a": np.linspace(-1, 1, 5) + k, "b": np.arange(10.0).reshape(5, 2) * np.pi})


def test_on_the_cpu_groups_are_copied_through_views_after_one_look_up_for_all(monkeypatch):
    """Three groups finalised, then copied either way, field by field and all at once: no copy
    kernel, and one launch that finds where all three trees lie; every value exact."""
    assert field_views.available()
    copies = _spy(monkeypatch, host_copies, "_copy")
    looks = _spy(monkeypatch, field_views, "_addresses")
    groups, made = _groups(3)
    for k, fields in enumerate(made):
        host_copies.write(zip(fields, _some_values(k)))
    back = host_copies.read(f for fields in made for f in fields)
    assert copies == [] and len(looks) == 1 and len(looks[0][0]) == 3
    for k in range(3):
        i32, vectors, struct = back[3 * k:3 * k + 3]
        expected = _some_values(k)
        assert i32.dtype == np.int32 and np.array_equal(i32, expected[0])
        assert np.array_equal(vectors, expected[1])
        assert struct["a"].dtype == np.float32 and np.array_equal(struct["a"], expected[2]["a"].astype(np.float32))
        assert np.array_equal(struct["b"], expected[2]["b"])
        # what Taichi's own copies read
        assert np.array_equal(made[k][1].to_numpy(), expected[1])
        assert np.array_equal(made[k][2].to_numpy()["b"], expected[2]["b"])
    for group in groups:
        group.destroy()


def test_a_read_is_a_copy_and_a_freed_groups_fields_have_no_view():
    groups, made = _groups(2)
    host_copies.write(zip(made[1], _some_values(1)))
    (i32,) = host_copies.read([made[1][0]])
    i32[0] = 99
    assert host_copies.read([made[1][0]])[0][0] == _some_values(1)[0][0]
    groups[0].destroy()
    assert field_views.views(made[0][0]) is None and field_views.views(made[1][0]) is not None
    assert np.array_equal(host_copies.read([made[1][1]])[0], _some_values(1)[1])
    groups[1].destroy()


def test_trees_of_an_earlier_runtime_are_not_looked_up():
    """A tree registered but never copied, then a new runtime (td.init): the new runtime's
    look-up leaves the old tree alone."""
    old = FieldGroup()
    old.scalar(ti.f64, (4,))
    old.finalize()
    td.init()
    groups, made = _groups(1)
    host_copies.write(zip(made[0], _some_values(0)))
    assert field_views.views(made[0][0]) is not None
    assert np.array_equal(host_copies.read([made[0][1]])[0], _some_values(0)[1])
    groups[0].destroy()


def test_a_tree_not_laid_out_as_read_is_copied_by_kernels(monkeypatch):
    """The look-up checks the layout it reads against the address of the tree's last element:
    with strides read twice too long, the fields get no view, and the kernels copy them."""
    real = field_views._layout
    monkeypatch.setattr(field_views, "_layout", lambda c: (lambda o, s: (o, tuple(2 * x for x in s)))(*real(c)))
    copies = _spy(monkeypatch, host_copies, "_copy")
    groups, made = _groups(1)
    host_copies.write(zip(made[0], _some_values(0)))
    assert field_views.views(made[0][1]) is None and copies
    assert np.array_equal(host_copies.read([made[0][1]])[0], _some_values(0)[1])
    groups[0].destroy()


def test_0d_fields_are_written_through_views_with_no_kernel_but_the_look_up(monkeypatch):
    """``write_through_views``: a group's 0-d scalars and vectors (a simulation's step flags, a
    grid's geometry) and an array, written straight into their memory on the CPU, each value
    cast to the field's type as Taichi then reads it; nothing launched but the look-up."""
    from taichi.lang.kernel_impl import Kernel
    group = FieldGroup()
    rows = group.scalar(ti.i32, (4,))
    flag = group.scalar(ti.i32)
    origin = group.vector(ti.f32)
    skin = group.scalar(ti.f64)
    group.finalize()
    launched, launch = [], Kernel.__call__
    monkeypatch.setattr(Kernel, "__call__", lambda k, *a, **kw: launched.append(k.func.__name__) or launch(k, *a, **kw))
    third = np.array([1 / 3, -2 / 3, 1e-3])
    assert host_copies.write_through_views([(flag, 928), (origin, third), (skin, 1e-300), (rows, [5, -6, 7, 8])])
    assert launched == ["_addresses"]
    monkeypatch.setattr(Kernel, "__call__", launch)
    assert flag[None] == 928 and skin[None] == 1e-300
    assert np.array_equal(origin[None].to_numpy(), third.astype(np.float32))
    assert np.array_equal(rows.to_numpy(), [5, -6, 7, 8])
    # written again: the same memory
    assert host_copies.write_through_views([(flag, 0)]) and flag[None] == 0
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        host_copies.write_through_views([(origin, [1.0, 2.0])])
    group.destroy()


def test_with_no_view_write_through_views_writes_nothing(kernel_copies):
    """Off the CPU (no view of any field), and for a field outside a group: False, and no
    field written, so that the caller launches its kernel instead."""
    group = FieldGroup()
    flag = group.scalar(ti.i32)
    group.finalize()
    assert not host_copies.write_through_views([(flag, 5)])
    assert flag[None] == 0
    group.destroy()


def test_a_field_outside_a_group_has_no_view_to_write_through():
    group = FieldGroup()
    flag = group.scalar(ti.i32)
    group.finalize()
    loose = ti.field(ti.i32, shape=())
    assert not host_copies.write_through_views([(flag, 5), (loose, 6)])
    assert flag[None] == 0 and loose[None] == 0
    group.destroy()


def test_a_simulation_whose_flags_and_grid_are_host_writes_steps_as_one_written_by_kernels(monkeypatch):
    """On the CPU a simulation's step flags, its workers' barrier counters and its grid's
    geometry are host writes through views: no ``clear_flags`` or ``_set_geometry`` kernel.
    Built with no views, as off the CPU, those kernels write them. Both hold the box's corner
    (from the simulation's origin) as the grid's origin and a whole number of cells across the
    box, and step to the same
    bits with the same rebuilds (in a periodic box off the origin, with a team of workers
    where there are two threads)."""
    from taichi.lang.kernel_impl import Kernel
    from taichi_dem.core import backend
    from helpers import lattice_cluster
    monkeypatch.setattr(backend, "WORKERS_FROM", 0)
    launched, launch = [], Kernel.__call__
    monkeypatch.setattr(Kernel, "__call__",
                        lambda k, *a, **kw: launched.append(k.func.__name__) or launch(k, *a, **kw))
    mat = td.Material()
    lo, side = 0.013, 5 * 2.02 * mat.radius

    def run():
        launched.clear()
        pos, vel, spin = lattice_cluster(5, mat.radius, spacing_factor=2.02, speed=0.5, seed=3,
                                         box=(np.full(3, lo), np.full(3, lo + side)))
        sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50), contacts_per_grain=32,
                            sort_every=0, periodic={a: (lo, lo + side) for a in "xyz"})
        sim.add_particles(pos, velocity=vel, angular_velocity=spin)
        sim.step(300)
        return sim, {"clear_flags", "_set_geometry"} & set(launched)

    viewed, viewed_kernels = run()
    with monkeypatch.context() as no_views:
        no_views.setattr(field_views, "views", lambda leaf: None)
        written, written_kernels = run()
    assert viewed_kernels == set() and written_kernels == {"clear_flags", "_set_geometry"}
    for sim in (viewed, written):
        grid = sim.contacts.grid
        assert np.allclose(grid.origin[None].to_numpy(), lo - sim.origin, rtol=0, atol=1e-15)   # relative to sim.origin
        cells = grid.inv_cell[None].to_numpy() * side
        assert np.allclose(cells, np.round(cells), rtol=1e-12, atol=0) and cells.min() >= 3
        assert grid.skin[None] == sim.skin
    assert viewed.rebuilds == written.rebuilds > 2
    a, b = viewed.snapshot(), written.snapshot()
    for key in ("position", "velocity", "angular_velocity", "angle"):
        assert np.array_equal(a[key], b[key]), key


def test_fields_outside_a_group_are_copied_too():
    loose = ti.Vector.field(2, ti.f64, shape=4)
    host_copies.write([(loose, np.arange(8.0).reshape(4, 2))])
    (back,) = host_copies.read([loose])
    assert np.array_equal(back, np.arange(8.0).reshape(4, 2))


def test_a_group_counts_the_bytes_of_the_fields_it_declares():
    """``FieldGroup.nbytes`` (the benchmarks' bytes per grain) counted by hand for the fixture's
    fields: every element of every vector, matrix and struct member at its own width."""
    group = FieldGroup()
    first = group.scalar(ti.f64, (7,))                            # 7 * 8     =  56
    group.vector(ti.f32, (7,))                                    # 7 * 3 * 4 =  84
    group.scalar(ti.i32, (3, 5))                                  # 15 * 4    =  60
    group.vector(ti.f64, (3, 5))                                  # 15 * 24   = 360
    group.scalar(ti.i32)                                          # 0-d: 4
    group.struct({"point": ti.types.vector(3, ti.f64), "radius": ti.f32,
                  "frame": ti.types.matrix(2, 2, ti.i8)}, (2,))   # 2 * (24 + 4 + 4) = 64
    assert group.nbytes == 56 + 84 + 60 + 360 + 4 + 64
    group.finalize()
    host_copies.read([first])        # laid out before it is destroyed (as in the fixture)
    group.destroy()
