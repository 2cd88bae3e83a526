"""Checkpoints: save, load, and resume the same trajectory bit for bit."""
import io
import re

import numpy as np
import pytest

import taichi_dem as td
from helpers import lattice_cluster
from taichi_dem.model.timestep import settling_material


def drum_scene(precision, twisting=None):
    mat = settling_material(td.Material())        # restitution 0.3: the grains come to rest in contact
    sim = td.Simulation(mat, td.Effects(rolling="sds", twisting=twisting), dt=td.dt_fraction(mat, 30),
                        precision=precision)
    drum = sim.add_wall(td.Drum(center=(0.3, 0.0, 0.0), axis=(0, 1, 0), radius=0.008, length=0.008,
                                angular_velocity=0.0))
    pos, vel, spin = lattice_cluster(3, mat.radius, spacing_factor=2.0, speed=0.005, seed=9)   # touching
    sim.add_particles(pos + [0.3, 0, -0.0046], velocity=vel, angular_velocity=spin)   # near the drum bottom
    return sim, drum


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_resumed_run_follows_the_uninterrupted_one_bit_for_bit(tmp_path, precision):
    a, drum = drum_scene(precision)
    a.step(4000)                    # settle on the drum bottom
    a.set_drum_speed(drum, 6.0)
    a.step(1000)
    path = str(tmp_path / "run.npz")
    a.save(path)
    a.step(800)
    b = td.Simulation.load(path)
    assert b.steps == 5000 and b.time == pytest.approx(5000 * a.dt, rel=1e-15)
    assert b.drum_speed(drum) == 6.0
    b.step(800)
    sa, sb = a.snapshot(), b.snapshot()
    for key in ("position", "velocity", "angular_velocity", "angle"):
        np.testing.assert_array_equal(sa[key], sb[key])
    assert a.drum_angle(drum) == b.drum_angle(drum)
    assert a.touching_pairs() == b.touching_pairs() > 0


def test_a_state_dict_continues_the_run_bit_for_bit_without_a_file():
    """Simulation.state_dict() is plain data (JSON-able config, numpy arrays), and
    Simulation.from_state_dict() continues from it exactly as from a checkpoint file."""
    import json
    a, drum = drum_scene("f64")
    a.step(4000)
    a.set_drum_speed(drum, 6.0)
    a.step(700)
    state = a.state_dict()
    json.dumps(state["config"])
    assert all(isinstance(v, np.ndarray) for v in state["arrays"].values())
    b = td.Simulation.from_state_dict(state)
    for sim in (a, b):
        sim.step(900)
    for key in ("position", "velocity", "angular_velocity", "angle"):
        np.testing.assert_array_equal(a.snapshot()[key], b.snapshot()[key])
    assert b.steps == a.steps == 5600 and b.drum_angle(drum) == a.drum_angle(drum)


HISTORIES = ("xi_t", "theta_r", "theta_tw")


def pair_histories(sim):
    """{(i, j): (xi_t, theta_r, ...)} of every listed pair of grains whose history is not zero."""
    pool = sim.pool
    count, partner = pool.count.to_numpy(), pool.partner.to_numpy()
    fields = [pool.dense(name) for name in HISTORIES if getattr(pool, name, None) is not None]
    out = {}
    for i in range(len(count)):
        for k in range(count[i]):
            values = tuple(np.atleast_1d(f[i, k]) for f in fields)
            if any(np.any(v != 0) for v in values):
                out[(i, int(partner[i, k]))] = values
    return out


def wall_histories(sim):
    return {name: getattr(sim._wall_set, name).to_numpy() for name in HISTORIES
            if getattr(sim._wall_set, name, None) is not None}


@pytest.mark.parametrize("twisting", [None, "sds"])
def test_checkpoint_keeps_contact_history(tmp_path, twisting):
    """Grains at rest in a turning drum, the contacts in stick: the spring histories are
    what hold them. The loaded simulation has the same contact partners, each with the
    same xi_t and theta_r (and theta_tw), and the same wall-contact histories, to the bit."""
    a, drum = drum_scene("f64", twisting)
    a.step(4000)
    a.set_drum_speed(drum, 6.0)
    a.step(500)
    a.save(str(tmp_path / "c.npz"))
    b = td.Simulation.load(str(tmp_path / "c.npz"))
    saved, loaded = pair_histories(a), pair_histories(b)
    # not a vacuous comparison: 10 pairs of the 27 grains, 6 grains on the walls, all in use
    assert len(saved) >= 5
    for q in range(2):
        assert sum(np.any(v[q] != 0) for v in saved.values()) == len(saved)
    if twisting:
        assert sum(np.any(v[2] != 0) for v in saved.values()) == len(saved)
    assert sorted(loaded) == sorted(saved)                                  # the same partners
    for pair, values in saved.items():
        for name, x, y in zip(HISTORIES, values, loaded[pair]):
            np.testing.assert_array_equal(y, x, err_msg=f"{name} of pair {pair}")
    saved_walls, loaded_walls = wall_histories(a), wall_histories(b)
    assert set(saved_walls) == {"xi_t", "theta_r"} | ({"theta_tw"} if twisting else set())
    assert set(loaded_walls) == set(saved_walls)
    for name, x in saved_walls.items():
        assert np.count_nonzero(np.any(x != 0, axis=-1) if x.ndim == 3 else x) >= 3, name
        np.testing.assert_array_equal(loaded_walls[name], x, err_msg=f"wall {name}")


def test_load_refuses_other_files(tmp_path):
    np.savez(tmp_path / "x.npz", config=np.array('{"format": "other"}'))
    with pytest.raises(ValueError, match="is not a 'taichi_dem checkpoint 1' file"):
        td.Simulation.load(str(tmp_path / "x.npz"))


@pytest.fixture(scope="module")
def checkpoint_bytes(tmp_path_factory):
    """The bytes of a real checkpoint: one grain above a plane."""
    sim = td.Simulation(td.Material(), td.Effects(), dt=1e-6)
    sim.add_wall(td.PlaneWall())
    sim.add_particles([[0.0, 0.0, 0.002]])
    path = tmp_path_factory.mktemp("ckpt") / "good.npz"
    sim.save(str(path))
    return path.read_bytes()


def _pickle(path, good):
    import pickle
    path.write_bytes(pickle.dumps({"position": np.zeros((1, 3))}))


def _text(path, good):
    path.write_text("step,x\n0,0.1\n")


def _npy(path, good):
    with open(path, "wb") as f:                     # np.save to a name of our choosing
        np.save(f, np.zeros((4, 3)))


def _truncated(path, good):
    path.write_bytes(good[: len(good) // 2])        # the zip's directory (at its end) is gone


def _altered(path, good):
    """One byte of an array changed: the zip member's CRC-32 no longer matches."""
    import zipfile
    members = zipfile.ZipFile(io.BytesIO(good)).infolist()
    k = [m.filename for m in members].index("state_position.npy")
    bad = bytearray(good)
    bad[members[k + 1].header_offset - 1] ^= 0xFF    # the last byte of its data (the next one's header follows)
    path.write_bytes(bytes(bad))


def _other_arrays(path, good):
    np.savez(path, position=np.zeros((3, 3)), velocity=np.ones((3, 3)))


def _config_not_json(path, good):
    np.savez(path, config=np.array("format: taichi_dem checkpoint 1"))


def _lacks_arrays(path, good):
    """A checkpoint's config with only some of its arrays."""
    with np.load(io.BytesIO(good)) as f:
        np.savez(path, config=f["config"], state_position=f["state_position"])


@pytest.mark.parametrize("make, match", [
    (_pickle, "numpy cannot read it as .npz"),
    (_text, "numpy cannot read it as .npz"),
    (_npy, "holds one numpy array of shape \\(4, 3\\), not an .npz archive"),
    (_truncated, "numpy cannot read it as .npz"),
    (_altered, "it is damaged, its arrays cannot be read"),
    (_other_arrays, "no 'config' entry \\(its entries: position, velocity\\)"),
    (_config_not_json, "its 'config' entry is not JSON"),
    (_lacks_arrays, "is not a complete 'taichi_dem checkpoint 1' file: it lacks 'state_velocity'"),
])
def test_load_names_the_file_that_is_not_a_checkpoint(tmp_path, checkpoint_bytes, make, match):
    """Whatever the file holds, load says which file is not a checkpoint and why, instead of
    numpy's "This file contains pickled (object) data" or a KeyError; the untouched bytes
    load (so each refusal is the change's doing)."""
    good = tmp_path / "good.npz"
    good.write_bytes(checkpoint_bytes)
    assert td.Simulation.load(str(good)).n_particles == 1
    path = tmp_path / "bad.npz"
    make(path, checkpoint_bytes)
    with pytest.raises(ValueError, match=match) as err:
        td.Simulation.load(str(path))
    assert repr(str(path)) in str(err.value)
    if make is not _lacks_arrays and make is not _npy:
        assert "is not a 'taichi_dem checkpoint 1' file (an .npz written by Simulation.save)" in str(err.value)


def test_load_of_a_missing_file_names_it(tmp_path):
    path = str(tmp_path / "nowhere" / "run.npz")
    with pytest.raises(FileNotFoundError, match=re.escape(f"checkpoint {path!r}: no such file")):
        td.Simulation.load(path)


def test_a_resumed_run_keeps_the_pool_it_had():
    """The pool's rows (the longest list) and its slots (all pairs) grow apart: a resumed run
    gets both as they were, not rows x N slots, and goes on to the bit."""
    from helpers import converging_cluster
    a = converging_cluster(1, 10**9)
    a.step(2300)
    assert a.pool.capacity > 1 and a.pool.slots < a.pool.capacity * a.n_particles
    b = td.Simulation.from_state_dict(a.state_dict())
    assert (b.pool.capacity, b.pool.slots) == (a.pool.capacity, a.pool.slots)
    for sim in (a, b):
        sim.step(300)
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(a.snapshot()[key], b.snapshot()[key])
