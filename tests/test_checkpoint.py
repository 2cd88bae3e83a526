"""Checkpoints: save, load, and resume the same trajectory bit for bit."""
import numpy as np
import pytest

import taichi_dem as td
from helpers import lattice_cluster
from taichi_dem.timestep import settling_material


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
