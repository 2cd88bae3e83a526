"""The scene runner: stages, frames and CSV rows at the right times with the right numbers,
bit-for-bit resume from an interruption in any stage, and a camera that frames any scene."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.walls.mesh_shapes import cylinder
from taichi_dem.walls.mesh_wall import cylinder_bounds
from taichi_dem.render import Camera
from taichi_dem.run.scene_runner import SceneRunner, Stage, run_scene
from taichi_dem.engine.simulation import Simulation

G = 9.81


def falling_grain(dt=1e-5, z0=0.5, vz0=0.0):
    sim = td.Simulation(td.Material(), td.Effects(gravity=(0, 0, -G)), dt=dt)
    sim.add_particles([[0.0, 0.0, z0]], velocity=[[0.0, 0.0, vz0]])
    return sim


def test_a_free_fall_is_recorded_at_the_frame_times_with_the_integrators_closed_form(tmp_path):
    """Symplectic Euler from rest: after n steps v = -g n dt and z = z0 - g dt^2 n (n + 1) / 2,
    exactly up to round-off. A frame every round(1 / (fps dt)) = 100 steps, the first at t = 0;
    a user's measure (the height) is a column of its own."""
    dt, z0, m = 1e-5, 0.5, td.Material().mass()
    sim = falling_grain(dt, z0)
    runner = SceneRunner(sim, [Stage("fall", steps=950)], str(tmp_path), fps=1000.0, checkpoint_every=0,
                         progress=False)
    rec = td.Recorder(str(tmp_path), sim, npz=False, vtk=False,
                      measures={"height_m": lambda snap, sim: snap["position"][0, 2]})
    r = runner.run(rec)
    steps = [row["frame"] * 100 if row["frame"] < 10 else 950 for row in rec.rows]
    assert len(rec.rows) == 11 and r["steps"] == 950       # frames at 0, 100, ..., 900 and the end, 950
    for row, n in zip(rec.rows, steps):
        assert row["time_s"] == pytest.approx(n * dt, rel=1e-12, abs=1e-15)
        assert row["max_speed_m_s"] == pytest.approx(G * n * dt, rel=1e-12, abs=1e-15)
        assert row["kinetic_energy_J"] == pytest.approx(0.5 * m * (G * n * dt) ** 2, rel=1e-12, abs=1e-20)
        assert row["height_m"] == pytest.approx(z0 - G * dt**2 * n * (n + 1) / 2, rel=1e-12)
        assert row["touching_pairs"] == 0
    header = open(tmp_path / "measures.csv").readline().strip().split(",")
    assert header == ["frame", "time_s", "kinetic_energy_J", "mean_speed_m_s", "max_speed_m_s", "touching_pairs",
                      "height_m"]


def bed(tmp_path=None):
    """40 grains dropped from a loose lattice into a box of four planes on a floor."""
    mat = td.Material()
    sim = td.Simulation(mat, td.Effects(rolling="sds"), dt=td.dt_fraction(mat, 20.0))
    for point, normal in (((0, 0, 0), (0, 0, 1)), ((-0.005, 0, 0), (1, 0, 0)), ((0.005, 0, 0), (-1, 0, 0)),
                          ((0, -0.003, 0), (0, 1, 0)), ((0, 0.003, 0), (0, -1, 0))):
        sim.add_wall(td.PlaneWall(point, normal))
    k = np.arange(40)
    rng = np.random.default_rng(1)
    pos = np.stack([-0.0035 + 0.0023 * (k % 4), -0.00115 + 0.0023 * ((k // 4) % 2), 0.0012 + 0.0023 * (k // 8)],
                   axis=1) + rng.uniform(-1e-4, 1e-4, (40, 3))
    sim.add_particles(pos)
    return sim, mat


def test_settle_then_run_resumes_bit_for_bit_from_an_interruption_in_either_stage(tmp_path, monkeypatch):
    """Settling (strong damping, not recorded) then the run with the grains' own material:
    a run killed in the settling stage, resumed, killed again in the run stage and resumed
    ends with the same CSV, frames and state as the run left alone; the run stage used the
    scene's material, not the settling one."""
    kw = dict(duration=0.01, settle=0.012, fps=500.0, checkpoint_every=2, snapshots=True, frames=True,
              renderer="software", width=64, height=48, movie=False, quiet=True)
    sim, mat = bed()
    whole = run_scene(sim, str(tmp_path / "whole"), **kw)
    assert whole["frames_taken"] == 6                # as settling ends, then every 2 ms: 5 more
    real_step = Simulation.step
    calls = {"n": 0}

    def killed_at(k):
        def step(self, n=1):
            calls["n"] += 1
            if calls["n"] == k:
                raise KeyboardInterrupt
            return real_step(self, n)
        return step

    cut = str(tmp_path / "cut")
    for kill in (4, 3, None):              # the 4th step call is in settling (6 of 2 ms), then 3rd of the run
        calls["n"] = 0
        if kill:
            monkeypatch.setattr(Simulation, "step", killed_at(kill))
        sim, _ = bed()
        try:
            if kill:
                with pytest.raises(KeyboardInterrupt):
                    run_scene(sim, cut, resume=os.path.exists(os.path.join(cut, "progress.json")), **kw)
            else:
                resumed = run_scene(sim, cut, resume=True, **kw)
        finally:
            monkeypatch.setattr(Simulation, "step", real_step)
        if kill == 4:
            assert json.load(open(os.path.join(cut, "progress.json")))["stages_begun"] == 1   # still settling
    assert open(os.path.join(cut, "measures.csv")).read() == open(tmp_path / "whole" / "measures.csv").read()
    assert resumed["steps"] == whole["steps"]
    for k in range(6):             # the same pictures: the camera frames the grains as they started
        assert open(os.path.join(cut, "frames", f"frame_{k:05d}.png"), "rb").read() == \
            open(tmp_path / "whole" / "frames" / f"frame_{k:05d}.png", "rb").read()
    a = np.load(tmp_path / "whole" / "snapshots" / "state_00005.npz")
    b = np.load(os.path.join(cut, "snapshots", "state_00005.npz"))
    np.testing.assert_array_equal(a["position"], b["position"])
    np.testing.assert_array_equal(a["angular_velocity"], b["angular_velocity"])
    saved = json.load(open(os.path.join(cut, "progress.json")))
    assert Simulation.load(os.path.join(cut, saved["checkpoint"])).material == mat


def test_stages_begin_with_their_action_and_frames_follow_from_the_first_recorded_stage(tmp_path):
    """Three stages: an unrecorded one, then two recorded ones whose actions set a drum's
    speed. The frames run every 100 steps from the first recorded step across the stage
    boundary (330 is not a multiple of 100), with one at the end; the drum turns by
    sum(omega_k steps_k dt)."""
    sim = td.Simulation(td.Material(), td.Effects(gravity=(0, 0, -G)), dt=1e-5)
    k = sim.add_wall(td.Drum(axis=(0, 1, 0), radius=0.02, length=0.01))
    sim.add_particles([[0.0, 0.0, -0.019]])
    stages = [Stage("wait", steps=250, frames=False),
              Stage("slow", steps=330, start=lambda s: s.set_drum_speed(k, 2.0)),
              Stage("fast", steps=200, start=lambda s: s.set_drum_speed(k, 5.0))]
    runner = SceneRunner(sim, stages, str(tmp_path), fps=1 / (100 * 1e-5), checkpoint_every=0, progress=False)
    rec = td.Recorder(str(tmp_path), sim, npz=False, vtk=False)
    runner.run(rec)
    times = [row["time_s"] for row in rec.rows]
    np.testing.assert_allclose(times, np.array([250, 350, 450, 550, 650, 750, 780]) * 1e-5, rtol=1e-12)
    assert sim.drum_angle(k) == pytest.approx((2.0 * 330 + 5.0 * 200) * 1e-5, rel=1e-12)


def test_bad_stages_and_runner_arguments_are_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="exactly one of duration"):
        Stage("x", duration=1.0, steps=10)
    with pytest.raises(ValueError, match="duration must be a finite number >= 0"):
        Stage("x", duration=-1.0)
    with pytest.raises(ValueError, match="steps must be an integer >= 0"):
        Stage("x", steps=2.5)
    with pytest.raises(TypeError, match="start must be a function"):
        Stage("x", steps=1, start=3)
    sim = falling_grain()
    with pytest.raises(ValueError, match="fps must be a finite number > 0"):
        SceneRunner(sim, [Stage("x", steps=1)], str(tmp_path), fps=0.0)
    with pytest.raises(TypeError, match="stages must be a non-empty list"):
        SceneRunner(sim, [], str(tmp_path))
    with pytest.raises(ValueError, match="resume: no checkpoint"):
        SceneRunner(sim, [Stage("x", steps=1)], str(tmp_path / "empty"), resume=True)
    with pytest.raises(ValueError, match="is a standard column"):
        td.Recorder(str(tmp_path), sim, measures={"time_s": lambda s, m: 0.0})


def test_wall_bounds_are_the_boxes_of_what_they_sweep():
    """A drum's box is its cylinder's: along y exactly (+-R, +-L/2, +-R); along an oblique axis
    the extremes of densely sampled rim points. A turning mesh's box holds every vertex at
    every angle and is reached by them; a still mesh's box is its vertices'."""
    d = td.Drum(axis=(0, 1, 0), radius=0.02, length=0.01)
    lo, hi = d.bounds()
    np.testing.assert_allclose(lo, [-0.02, -0.005, -0.02], atol=1e-15)
    np.testing.assert_allclose(hi, [0.02, 0.005, 0.02], atol=1e-15)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    d = td.Drum(center=(0.1, 0, 0), axis=tuple(axis), radius=0.02, length=0.01)
    a = np.cross(axis, [1, 0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    t = np.linspace(0, 2 * np.pi, 20001)
    rim = np.concatenate([np.asarray(d.center) + s * 0.005 * axis + 0.02 * (np.outer(np.cos(t), a)
                                                                           + np.outer(np.sin(t), b))
                          for s in (-1, 1)])
    lo, hi = d.bounds()
    np.testing.assert_allclose(lo, rim.min(axis=0), atol=1e-9)
    np.testing.assert_allclose(hi, rim.max(axis=0), atol=1e-9)
    v, f = cylinder(0.02, 0.01, 16, axis=(0, 1, 0))
    still = td.MeshWall(v, f, axis=(0, 1, 0))
    np.testing.assert_array_equal(still.bounds()[0], v.min(axis=0))
    turning = td.MeshWall(v, f, axis=(1, 0, 0), angular_velocity=1.0)
    lo, hi = turning.bounds()
    turned = []
    for angle in np.linspace(0, 2 * np.pi, 721):
        c, s = math.cos(angle), math.sin(angle)
        turned.append(v @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]).T)
    turned = np.concatenate(turned)
    assert np.all(turned >= lo - 1e-12) and np.all(turned <= hi + 1e-12)
    np.testing.assert_allclose(turned.min(axis=0), lo, atol=1e-6)
    np.testing.assert_allclose(turned.max(axis=0), hi, atol=1e-6)
    assert td.PlaneWall().bounds() is None
    np.testing.assert_allclose(cylinder_bounds((0, 0, 0), (0, 0, 1), 1.0, -2.0, 3.0)[1], [1, 1, 3])


def test_the_scene_camera_sees_every_grain_and_wall_it_frames():
    """Grains on a floor beside a mesh box: every grain centre and every mesh vertex projects
    inside the picture, and the box fills it (the extreme points reach the margin)."""
    sim, _ = bed()
    v, f = cylinder(0.004, 0.004, 8, center=(0.02, 0.0, 0.004), axis=(0, 0, 1))
    sim.add_wall(td.MeshWall(v, f))
    cam = Camera.for_scene(sim, width=320, height=200)
    assert np.allclose(cam.basis()[2], [0, 1, 0])          # looks along +y, gravity down the image
    pts = np.concatenate([sim.snapshot()["position"], v])
    px = cam.project(pts)
    assert np.all((px[:, 0] > 0) & (px[:, 0] < 320) & (px[:, 1] > 0) & (px[:, 1] < 200))
    assert px[:, 0].max() - px[:, 0].min() > 0.7 * 320      # the scene's width fills the frame
    with pytest.raises(ValueError, match="no grains and no wall with an extent"):
        Camera.for_scene(td.Simulation())


def test_run_scene_writes_frames_a_movie_and_measures_of_any_scene(tmp_path):
    """A box of planes, framed by the scene camera: PNG frames, movie, CSV and snapshots, in
    the layout the docs give."""
    sim, _ = bed()
    r = run_scene(sim, str(tmp_path), duration=0.004, fps=1000.0, width=96, height=64, quiet=True,
                  renderer="software", name="bed")
    assert len(os.listdir(tmp_path / "frames")) == len(r["rows"]) == 5
    for name in ("bed.mp4", "bed.gif", "measures.csv", "progress.json"):
        assert os.path.getsize(tmp_path / name) > 0
    assert len([f for f in os.listdir(tmp_path / "snapshots") if f.endswith(".vtu")]) == 5


def test_a_resume_that_does_not_match_the_run_is_refused_and_a_fresh_run_clears_the_old_one(tmp_path):
    """Resuming with another fps (another frame spacing) is refused by name; a fresh run in a
    used folder removes its progress.json and checkpoints, so a later resume cannot pick up
    the earlier run's state."""
    kw = dict(duration=0.004, fps=1000.0, frames=False, snapshots=False, movie=False, quiet=True,
              checkpoint_every=2)
    sim, _ = bed()
    run_scene(sim, str(tmp_path), **kw)
    assert os.path.exists(tmp_path / "progress.json")
    sim, _ = bed()
    with pytest.raises(ValueError, match="steps_per_frame"):
        run_scene(sim, str(tmp_path), resume=True, **{**kw, "fps": 500.0})
    sim, _ = bed()
    SceneRunner(sim, [Stage("x", steps=10)], str(tmp_path), progress=False)
    assert not [f for f in os.listdir(tmp_path) if f == "progress.json" or f.startswith("checkpoint_")]
    with pytest.raises(ValueError, match="finite number > 0"):
        run_scene(bed()[0], str(tmp_path), duration=float("nan"))


def test_the_readme_example_runs_in_a_fresh_process(tmp_path):
    """run_scene as a script calls it, without td.init(): frames, CSV and movie are written."""
    script = f"""
import numpy as np, taichi_dem as td
mat = td.Material()
sim = td.Simulation(mat, td.Effects(rolling="sds"), dt=td.dt_fraction(mat, 20))
sim.add_wall(td.PlaneWall((0, 0, 0), (0, 0, 1)))
sim.add_particles([[0, 0, 0.0012], [0.0021, 0, 0.0012]])
r = td.run_scene(sim, {str(tmp_path)!r}, duration=0.004, settle=0.002, fps=1000, width=64, height=48,
                 renderer="software", quiet=True,
                 measures={{"top_m": lambda snap, sim: float(snap["position"][:, 2].max())}})
print(len(r["rows"]), sorted(k for k in r if k in ("mp4", "gif", "csv", "frames")))
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[-2] == "5 ['csv', 'frames', 'gif', 'mp4']"
    assert open(tmp_path / "measures.csv").readline().strip().endswith(",touching_pairs,top_m")
