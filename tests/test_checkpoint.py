"""Checkpoints: save, load, and resume the same trajectory bit for bit."""
import numpy as np
import pytest

import taichi_dem as td
from helpers import lattice_cluster
from taichi_dem.timestep import settling_material


def drum_scene(precision):
    mat = settling_material(td.Material())        # restitution 0.3: the grains come to rest in contact
    sim = td.Simulation(mat, td.Effects(rolling="sds"), dt=td.dt_fraction(mat, 30), precision=precision)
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


def test_checkpoint_keeps_contact_history(tmp_path):
    """A frictional contact in stick: the spring history is what holds it, and survives."""
    a, drum = drum_scene("f64")
    a.step(4000)
    a.set_drum_speed(drum, 6.0)
    a.step(500)
    a.save(str(tmp_path / "c.npz"))
    b = td.Simulation.load(str(tmp_path / "c.npz"))
    xi_a = a.pool.xi_t.to_numpy()[a.pool.count.to_numpy() > 0]
    assert np.abs(xi_a).max() > 0
    wall_a = a._wall_set.xi_t.to_numpy()
    np.testing.assert_array_equal(b._wall_set.xi_t.to_numpy(), wall_a)


def test_load_refuses_other_files(tmp_path):
    np.savez(tmp_path / "x.npz", config=np.array('{"format": "other"}'))
    with pytest.raises(ValueError, match="is not a 'taichi_dem checkpoint 1' file"):
        td.Simulation.load(str(tmp_path / "x.npz"))
