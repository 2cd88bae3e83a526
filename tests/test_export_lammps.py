"""`taichi-dem export lammps`: the deck and data file hold the scene (grains, box, dt), and LAMMPS
running them gives taichi_dem's physics: the head-on restitution, one grain's path along the turning
drum's shell and end walls with their own materials, and a small drum's settled bed and tilt."""
import dataclasses
import os
import re
import shutil

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem import cli
from taichi_dem.analysis.collision import head_on
from taichi_dem.bench.lammps_vs_taichi import (MAX_IMBALANCE, drum_observables, rank_balance, run_lammps, taichi_rows, thermo_rows)
from taichi_dem.export import lammps
from taichi_dem.model.timestep import dt_fraction
from taichi_dem.scenes import collision, drum

needs_lammps = pytest.mark.skipif(shutil.which("lmp") is None, reason="needs LAMMPS (lmp)")
SMALL = drum.DrumOptions(drum_radius=0.015, length=0.008, periodic=True, settle=0.3, duration=0.3)   # 267 grains


def read_data(path):
    """(atom count, box ((lo, hi) in x, y, z), rows id type diameter density x y z) of a data file."""
    text = open(path).read()
    box = [tuple(map(float, re.search(rf"(\S+) (\S+) {a}lo {a}hi", text).groups())) for a in "xyz"]
    atoms = text.split("Atoms # sphere")[1].split("Velocities")[0]
    return int(re.search(r"^(\d+) atoms", text, re.M).group(1)), box, np.loadtxt(atoms.strip().splitlines())


def deck_value(deck: str, name: str) -> str:
    """The default of the deck's index variable ``name``."""
    return re.search(rf"^variable\s+{name}\s+index\s+(\S+)", deck, re.M).group(1)


def read_dump(path):
    """Each frame's first grain: id radius x y z vx vy vz wx wy wz."""
    return np.array([[float(x) for x in block.split("\n")[1].split()]
                     for block in open(path).read().split("ITEM: ATOMS")[1:]])


def test_the_data_file_and_deck_hold_the_scenes_grains_box_and_time_step(tmp_path):
    paths = lammps.export("drum", SMALL, str(tmp_path))
    sim, mat, _, position = drum.build(SMALL)
    n, box, atoms = read_data(paths["data"])
    assert n == len(atoms) == sim.n_particles == 267
    np.testing.assert_array_equal(atoms[:, 0], np.arange(1, n + 1))
    np.testing.assert_array_equal(atoms[:, 2], 2 * sim.snapshot()["radius"])       # diameters
    assert np.all(atoms[:, 3] == mat.density)
    np.testing.assert_array_equal(atoms[:, 4:7], position)                          # the fill, exactly
    assert box[1] == (-SMALL.length / 2, SMALL.length / 2)                          # the period along y
    assert box[0] == box[2] == (-1.02 * SMALL.drum_radius, 1.02 * SMALL.drum_radius)
    deck = open(paths["deck"]).read()
    assert re.search(r"^boundary\s+f p f$", deck, re.M) and re.search(r"^processors\s+\* \* 1$", deck, re.M)
    assert float(deck_value(deck, "dt")) == sim.dt and float(deck_value(deck, "skin")) == 0.2 * mat.radius
    steps = lammps.drum_steps(SMALL, sim.dt)
    assert (steps.settle, steps.rotate, steps.every) == (round(0.3 / sim.dt), 8 * steps.every, round(0.04 / sim.dt))
    assert [int(deck_value(deck, k)) for k in ("settle_steps", "rotate_steps", "frame_steps")] == \
        [steps.settle, steps.rotate, steps.every]
    assert float(deck_value(deck, "gn_settle")) == sim.material.gamma_n > 100 * mat.gamma_n   # the settling damping
    assert float(deck_value(deck, "kr_grains")) == mat.k_r / (mat.radius / 2) ** 2            # R* = R/2
    assert float(deck_value(deck, "krw_grains")) == mat.k_r / mat.radius ** 2                  # R* = R on a wall
    assert "region          ends" not in deck and "twisting sds" not in deck


def test_a_two_size_drum_exports_both_sizes_and_the_smaller_ones_time_step(tmp_path):
    o = dataclasses.replace(SMALL, species="1e-3:0.5,0.5e-3:0.5", drum_radius=0.012, length=0.007)
    paths = lammps.export("drum", o, str(tmp_path))
    sim, mat, _, position = drum.build(o)
    n, _, atoms = read_data(paths["data"])
    diameters, counts = np.unique(atoms[:, 2], return_counts=True)
    np.testing.assert_array_equal(diameters, [1e-3, 2e-3])
    assert counts[0] / counts[1] == pytest.approx(8.0, rel=0.05)         # equal volumes of each
    np.testing.assert_array_equal(atoms[:, 4:7], position)
    deck = open(paths["deck"]).read()
    # dt of the smallest pair: t_c / 20 of two 0.5 mm grains
    assert float(deck_value(deck, "dt")) == sim.dt == pytest.approx(
        dt_fraction(mat, 20.0, radius=5e-4), rel=1e-12)
    assert "species 1e-3:0.5,0.5e-3:0.5" in deck


def test_flat_end_walls_take_their_own_materials(tmp_path):
    o = dataclasses.replace(SMALL, periodic=False, wall_mu=0.3, end_wall_mu=0.1, twisting="sds")
    deck = open(lammps.export("drum", o, str(tmp_path))["deck"]).read()
    _, box, _ = read_data(tmp_path / "data.grains")
    assert re.search(r"^boundary\s+f f f$", deck, re.M) and box[1][1] > o.length / 2
    assert re.search(r"^region\s+ends cylinder y 0 0 0.015 -0.004 0.004 side in open 3 rotate v_theta", deck, re.M)
    assert (float(deck_value(deck, "mu_shell")), float(deck_value(deck, "mu_ends"))) == (0.3, 0.1)
    assert float(deck_value(deck, "mutw_grains")) == td.Material().mu_tw
    fixes = re.findall(r"^fix\s+(shell|ends) all wall/gran/region granular(.*?)region \1$", deck, re.M | re.S)
    # each surface its own coefficients in both phases (no redefinition when the material switches)
    assert [(name, "_shell}" in words, "_ends}" in words, "twisting sds" in words) for name, words in fixes] == \
        [("shell", True, False, True), ("ends", False, True, True)]


@needs_lammps
def test_head_on_restitution_in_lammps_is_the_closed_forms_and_taichi_dems(tmp_path):
    o = collision.CollisionOptions()
    paths = lammps.export("collision", o, str(tmp_path))
    mat, fx, dt = lammps.collision_model(o)

    def restitution(**changes):
        text = run_lammps(paths["deck"], changes, 1, str(tmp_path))
        return float(re.search(r"^RESTITUTION (\S+)", text, re.M).group(1))

    e_lammps, e_closed = restitution(), td.restitution(mat)
    e_td = head_on(mat, fx, speed=o.speed, dt=dt).restitution
    # 0.993156 in LAMMPS, closed form 0.993159, taichi_dem 0.993156: agreement to 3e-6
    assert abs(e_lammps / e_closed - 1) < 2e-5 and abs(e_lammps / e_td - 1) < 2e-5
    # a dashpot 30 % off moves e by 2e-3: far outside
    off = restitution(gn_grains=1.3 * mat.gamma_n)
    assert abs(off / e_closed - 1) > 50 * 2e-5


@needs_lammps
def test_one_grain_follows_the_same_path_along_the_turning_shell_and_end_wall(tmp_path):
    """One spinning grain at the bottom of the turning flat-ended drum, thrown at an end wall:
    not chaotic, so both codes must trace it alike. The deck's own regions, wall fixes and
    materials (shell mu 0.3, end walls mu 0.1, twisting sds) run it, from a data file of one grain."""
    o = dataclasses.replace(SMALL, periodic=False, wall_mu=0.3, end_wall_mu=0.1, twisting="sds")
    paths = lammps.export("drum", o, str(tmp_path))
    sim, mat, k, _ = drum.build(o)
    r = mat.radius
    start = dict(position=[[0.0, o.length / 2 - r - 1e-4, -(o.drum_radius - r)]], velocity=[[0.02, 0.05, 0.0]],
                 angular_velocity=[[5.0, 20.0, 30.0]])
    lammps.write_data(paths["data"], lammps.drum_box(o.drum_radius, o.length, False), start["position"], [r],
                      mat.density, start["velocity"], start["angular_velocity"])
    every, steps = 2000, 40000

    def lammps_path(**changes):
        run_lammps(paths["deck"], {"settle_steps": 0, "rotate_steps": steps, "frame_steps": every, **changes}, 1,
                   str(tmp_path))
        return read_dump(tmp_path / "dump.grains")

    ours = td.Simulation(mat, sim.effects, dt=sim.dt)
    ours.add_wall(dataclasses.replace(sim.walls[k], angular_velocity=o.angular_velocity))
    ours.add_particles(radius=r, **start)
    path = []
    for j in range(steps // every + 1):
        if j:
            ours.step(every)
        snap = ours.snapshot()
        path.append(np.concatenate([snap["position"][0], snap["angular_velocity"][0]]))
    path, lmp = np.array(path), lammps_path()
    assert np.ptp(lmp[:, 3]) > 3e-3                          # it bounces off the end wall: 3.3 mm along y
    # its path agrees to 0.15 mm (it did to 0.08 mm; LAMMPS's wall rolling law leaves out the
    # wall's spin); with the end walls' mu 0.3 instead of 0.1 it was 0.52 mm off
    assert np.abs(path[:, :3] - lmp[:, 2:5]).max() < 1.5e-4
    assert np.abs(path[:, :3] - lammps_path(mu_ends=0.3)[:, 2:5]).max() > 3e-4
    # its spin about the shell's normal, which twisting brakes, to 1 rad/s (0.15; without
    # twisting in LAMMPS 10.5 rad/s off)
    assert np.abs(path[:, 5] - lmp[:, 10]).max() < 1.0


@needs_lammps
@pytest.mark.slow          # 45 s: both codes settle and turn the drum
def test_a_small_drum_settles_and_tilts_alike_in_both_codes(tmp_path):
    """The exported deck of a small periodic drum against taichi_dem's run of the same scene.
    Both runs are chaotic from the first settling step (a dt 1e-13 off in LAMMPS moves the
    settled bed's contacts by 1.5 %), so the tolerances are 3 standard deviations of the
    difference of two runs, from runs with dt changed by 1e-13 (8 of LAMMPS, 4 of taichi_dem):
    contacts per grain of the settled bed LAMMPS 4.139 +- 0.061, taichi_dem 4.152 +- 0.067; the
    tilt of the centre of mass over the 0.3 s of rotation 21.10 +- 0.66 and 20.78 +- 0.31 deg; the
    mean contacts per grain over the rotation (a bouncing bed of nearly elastic grains) 2.46 +-
    4.9 % and 2.42 +- 5.9 %. LAMMPS with mu 0.4 tilted 1.1 deg less (not caught); with the drum
    at rest the bed does not tilt."""
    paths = lammps.export("drum", SMALL, str(tmp_path))
    lmp = thermo_rows(run_lammps(paths["deck"], {"thermo_steps": 1000}, 1, str(tmp_path)))
    sim, mat, k, _ = drum.build(SMALL)
    steps = lammps.drum_steps(SMALL, sim.dt)
    sim.step(steps.settle)
    sim.set_material(mat)
    sim.set_drum_speed(k, SMALL.angular_velocity)
    ours = taichi_rows(sim, [steps.settle + row[0] for row in lmp])
    assert lmp[-1][0] == steps.rotate and ours[-1][0] == steps.settle + steps.rotate
    assert abs(ours[0][2] / lmp[0][2] - 1) < 0.07                 # the settled bed's contacts per grain
    (z_td, tilt_td), (z_lmp, tilt_lmp) = drum_observables(ours), drum_observables(lmp)
    assert tilt_lmp > 15 and abs(tilt_td - tilt_lmp) < 2.2        # deg
    assert abs(z_td / z_lmp - 1) < 0.25


@needs_lammps
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs mpirun")
def test_two_ranks_split_the_drum_across_not_up(tmp_path):
    paths = lammps.export("drum", SMALL, str(tmp_path))
    text = run_lammps(paths["deck"], {"settle_steps": 2000, "rotate_steps": 0}, 2, str(tmp_path))
    assert "2 by 1 by 1 MPI processor grid" in text and rank_balance(text) < MAX_IMBALANCE


def test_the_command_writes_the_deck_and_data_file(tmp_path, capsys):
    cli.main(["export", "lammps", "drum", "--periodic", "--rpm", "45", "--out", str(tmp_path)])
    assert sorted(os.listdir(tmp_path)) == ["data.grains", "in.drum"]
    deck = open(tmp_path / "in.drum").read()
    assert float(deck_value(deck, "omega")) == drum.DrumOptions(rpm=45).angular_velocity
    assert "mpirun" in capsys.readouterr().out
    cli.main(["export", "lammps", "collision", "--speed", "0.3", "--out", str(tmp_path / "c")])
    assert float(deck_value(open(tmp_path / "c" / "in.collision").read(), "speed")) == 0.3


@pytest.mark.parametrize("argv, message", [
    (["export", "lammps", "bed"], "argument SCENE: invalid choice: 'bed' (choose from 'drum', 'collision')"),
    (["export", "lammps", "drum", "--rpm", "-1"], "argument --rpm: must be a finite number >= 0"),
    (["export", "vtk", "drum"], "argument FORMAT: invalid choice: 'vtk'"),
])
def test_bad_input_exits_2_naming_it(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err


def test_what_lammps_cannot_express_is_refused(tmp_path):
    with pytest.raises(SystemExit, match="rolling 'viscous' has no exact LAMMPS form"):
        cli.main(["export", "lammps", "drum", "--rolling", "viscous", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="no LAMMPS export for scene 'bed'"):
        lammps.export("bed", None, str(tmp_path))
    with pytest.raises(TypeError, match="must be a DrumOptions"):
        lammps.export("drum", collision.CollisionOptions(), str(tmp_path))
