"""Rotating drum: the main job. Fill a horizontal drum, settle it, rotate it, render it.

    python scenes/rotating_drum.py                      # the default drum -> renders/rotating_drum/
    python scenes/rotating_drum.py --rpm 45 --fill 0.4 --rolling viscous --coloring initial

Recipe: Table 1 grains (R = 1 mm) fill ~33 % of a drum of radius 25 mm and
axial length 10 mm (flat end walls, or a periodic axis with --periodic), placed
on a loose lattice without overlap (seeded numpy), then settled under gravity
for --settle seconds with strong temporary damping (restitution 0.3, drum at
rest; this phase is not measured), then rotated at --rpm with Table 1's
coefficients for --duration seconds. Each frame writes a PNG, a row of flow
numbers (dynamic angle of repose, Froude number, energy) to flow.csv, and an
NPZ and a VTK snapshot; the end writes drum.mp4, drum.gif and the angle plot.
The time step is t_c / --dt-fraction (default 20: 1/8.7 of the stability bound).
"""
import argparse
import contextlib
import json
import math
import os
import sys
import time

import numpy as np

import taichi_dem as td
from taichi_dem import timestep
from taichi_dem.fill import fill_drum, grains_for_fill, radii
from taichi_dem.io.atomic import write_text
from taichi_dem.recorder import DrumRecorder
from taichi_dem.render import COLORINGS, RENDERERS, DrumCamera, make_renderer

# ---- the default scene, SI units ---------------------------------------------------------
DRUM_RADIUS = 0.025        # m
DRUM_LENGTH = 0.010        # m, axial
FILL = 0.33                # fraction of the drum volume taken by the settled bed
RPM = 30.0                 # drum speed, revolutions per minute (Fr = 0.025: rolling regime)
SETTLE = 0.25              # s of settling with strong damping before rotating
DURATION = 1.5             # s of rotation, measured
FPS = 20.0                 # frames per simulated second
GRAVITY = (0.0, 0.0, -9.81)
AXIS = (0.0, 1.0, 0.0)     # horizontal drum axis; gravity -z is down the image


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rpm", type=float, default=RPM, help="drum speed [rev/min], >= 0")
    p.add_argument("--fill", type=float, default=FILL, help="fill fraction of the drum volume, in (0, 1]")
    p.add_argument("--drum-radius", type=float, default=DRUM_RADIUS, help="[m]")
    p.add_argument("--length", type=float, default=DRUM_LENGTH, help="axial length [m]")
    p.add_argument("--grain-radius", type=float, default=td.Material().radius, help="[m]")
    p.add_argument("--spread", type=float, default=0.0, help="polydispersity: radii in R(1 +- spread)")
    p.add_argument("--periodic", action="store_true", help="periodic axis instead of end walls")
    p.add_argument("--settle", type=float, default=SETTLE, help="settling time [s], >= 0")
    p.add_argument("--duration", type=float, default=DURATION, help="rotation time [s], > 0")
    p.add_argument("--fps", type=float, default=FPS, help="frames per simulated second, > 0")
    p.add_argument("--dt-fraction", type=float, default=20.0, help="dt = t_c / this")
    p.add_argument("--precision", default="f64", choices=("f32", "f64"))
    p.add_argument("--rolling", default="sds", choices=("sds", "viscous", "none"))
    p.add_argument("--no-tangential", action="store_true", help="frictionless grains")
    p.add_argument("--coloring", default="speed", help=f"one of {COLORINGS}")
    p.add_argument("--renderer", default="auto", help=f"one of {RENDERERS}")
    p.add_argument("--width", type=int, default=800)
    p.add_argument("--height", type=int, default=600)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=os.path.join("renders", "rotating_drum"), help="output folder")
    p.add_argument("--no-snapshots", action="store_true", help="skip the NPZ and VTK files")
    p.add_argument("--no-movie", action="store_true")
    p.add_argument("--checkpoint-every", type=int, default=5,
                   help="frames between checkpoints (0: none); an interrupted run resumes with --resume")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--arch", default=None, help="cpu or gpu (default: $TAICHI_DEM_ARCH or cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    check_args(args)
    return args


def check_args(a):
    """Refuse options no drum can have, naming the option and what is allowed."""
    if not (a.rpm >= 0 and math.isfinite(a.rpm)):
        raise ValueError(f"--rpm must be a finite number >= 0, got {a.rpm}")
    if not 0 < a.fill <= 1:
        raise ValueError(f"--fill must be in (0, 1], got {a.fill}")
    for name in ("drum_radius", "length", "grain_radius", "duration", "fps", "dt_fraction"):
        v = getattr(a, name)
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {v}")
    if a.settle < 0:
        raise ValueError(f"--settle must be >= 0, got {a.settle}")
    if not 0 <= a.spread < 1:
        raise ValueError(f"--spread must be in [0, 1), got {a.spread}")
    if a.coloring not in COLORINGS:
        raise ValueError(f"--coloring must be one of {COLORINGS}, got {a.coloring!r}")
    if a.renderer not in RENDERERS:
        raise ValueError(f"--renderer must be one of {RENDERERS}, got {a.renderer!r}")
    if a.checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every must be >= 0, got {a.checkpoint_every}")
    if a.width < 16 or a.height < 16:
        raise ValueError("--width and --height must be at least 16 pixels")


def build(a):
    """Material, effects, drum and grains of the scene: the recipe."""
    mat = td.Material(radius=a.grain_radius)
    fx = td.Effects(tangential=not a.no_tangential, rolling=None if a.rolling == "none" else a.rolling,
                    gravity=GRAVITY)
    omega = a.rpm * 2 * math.pi / 60.0
    drum = td.Drum(center=(0.0, 0.0, 0.0), axis=AXIS, radius=a.drum_radius, length=a.length,
                   angular_velocity=0.0, end_walls=not a.periodic)
    r = radii(grains_for_fill(drum, a.grain_radius, a.fill), a.grain_radius, a.spread, seed=a.seed)
    dt = timestep.dt_fraction(mat, a.dt_fraction, radius=float(r.min()))
    periodic = {"y": (-a.length / 2, a.length / 2)} if a.periodic else None
    sim = td.Simulation(timestep.settling_material(mat), fx, dt=dt, precision=a.precision, periodic=periodic)
    drum_index = sim.add_wall(drum)
    position = fill_drum(drum, r, GRAVITY, seed=a.seed)
    sim.add_particles(position, radius=r)
    return sim, mat, drum_index, omega, position


def save_progress(out, sim, frames_done):
    """Checkpoint after ``frames_done`` frames: the state file first, then progress.json
    naming it, then the older state file goes; an interruption anywhere leaves a pair
    that belongs together."""
    name = f"checkpoint_{frames_done:05d}.npz"
    sim.save(os.path.join(out, name))
    progress = os.path.join(out, "progress.json")
    old = json.load(open(progress))["checkpoint"] if os.path.exists(progress) else None
    write_text(progress, json.dumps({"checkpoint": name, "frames_done": frames_done}))
    if old and old != name:
        with contextlib.suppress(FileNotFoundError):
            os.remove(os.path.join(out, old))


def run(argv=None) -> dict:
    """Run the scene; return the paths written and the timings."""
    a = parse_args(argv)
    td.init(arch=a.arch) if a.arch else td.ensure_initialized()
    wall_start = time.perf_counter()
    sim, mat, drum_index, omega, position = build(a)
    progress = os.path.join(a.out, "progress.json")
    frames_done = 0
    if a.resume:
        if not os.path.exists(progress):
            raise ValueError(f"--resume: no checkpoint in {a.out} (progress.json is missing)")
        saved = json.load(open(progress))
        sim = td.Simulation.load(os.path.join(a.out, saved["checkpoint"]))
        frames_done = saved["frames_done"]
        position = np.load(os.path.join(a.out, "initial_position.npy"))
    else:
        os.makedirs(a.out, exist_ok=True)
        np.save(os.path.join(a.out, "initial_position.npy"), position)
    drum = sim.walls[drum_index]
    camera = DrumCamera.along_axis(drum, GRAVITY, a.width, a.height)
    renderer = make_renderer(a.renderer, camera, sim.n_particles, origin=drum.center)
    initial_h = position[:, 0]
    rec = DrumRecorder(a.out, sim, drum_index, renderer, a.coloring, GRAVITY, initial_h,
                       npz=not a.no_snapshots, vtk=not a.no_snapshots)
    steps_per_frame = max(1, int(round(1.0 / (a.fps * sim.dt))))
    settle_steps = int(round(a.settle / sim.dt))
    n_frames = int(round(a.duration * a.fps))
    total = settle_steps + n_frames * steps_per_frame
    bar = None
    if not a.quiet:
        from tqdm import tqdm
        bar = tqdm(total=round(total * sim.dt, 6), initial=round(sim.steps * sim.dt, 6), unit="s sim",
                   desc="drum", file=sys.stderr,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} s simulated "
                              "[{elapsed}<{remaining}] {postfix}")
    sim_seconds = 0.0
    if frames_done == 0:
        # settle: drum at rest, strong damping; not measured
        done = 0
        while done < settle_steps:
            n = min(steps_per_frame, settle_steps - done)
            t0 = time.perf_counter()
            sim.step(n)
            sim_seconds += time.perf_counter() - t0
            done += n
            if bar:
                bar.set_postfix_str("settling")
                bar.update(round(n * sim.dt, 6))
        # rotate with Table 1's coefficients, one frame every 1/fps s
        sim.set_material(mat)
        sim.set_drum_speed(drum_index, omega)
        rec.frame(measure=True)
        frames_done = 1
        if a.checkpoint_every:
            save_progress(a.out, sim, frames_done)
    else:
        rec.resume(frames_done)
    for k in range(frames_done - 1, n_frames):
        t0 = time.perf_counter()
        sim.step(steps_per_frame)
        sim_seconds += time.perf_counter() - t0
        row = rec.frame()
        frames_done = k + 2
        if a.checkpoint_every and (frames_done % a.checkpoint_every == 0 or k == n_frames - 1):
            save_progress(a.out, sim, frames_done)
        if bar:
            bar.set_postfix_str(f"frames {frames_done}/{n_frames + 1}, angle {row['angle_of_repose_deg']:.1f} deg")
            bar.update(round(steps_per_frame * sim.dt, 6))
    if bar:
        bar.close()
    t0 = time.perf_counter()
    outputs = rec.finish(a.fps, movie=not a.no_movie)
    finish_seconds = time.perf_counter() - t0
    wall = time.perf_counter() - wall_start
    result = dict(outputs, renderer=renderer.name, grains=sim.n_particles, steps=sim.steps, dt=sim.dt,
                  wall_seconds=wall, simulate_seconds=sim_seconds, render_seconds=rec.render_seconds,
                  output_seconds=rec.io_seconds + finish_seconds, rows=rec.rows)
    return result


def main(argv=None):
    try:
        r = run(argv)
    except ValueError as e:
        sys.exit(f"rotating_drum: {e}")
    steady = [row["angle_of_repose_deg"] for row in r["rows"][len(r["rows"]) // 2:]]
    print(f"{r['grains']} grains, {r['steps']} steps of {r['dt']:.3g} s, renderer: {r['renderer']}")
    print(f"wall {r['wall_seconds']:.1f} s: simulate {r['simulate_seconds']:.1f} s, render "
          f"{r['render_seconds']:.1f} s ({100 * r['render_seconds'] / r['wall_seconds']:.1f} %), "
          f"files and movie {r['output_seconds']:.1f} s")
    print(f"dynamic angle of repose (second half): {np.nanmean(steady):.1f} deg, Froude "
          f"{r['rows'][-1]['froude']:.3g}")
    for key in ("frames", "mp4", "gif", "csv", "plot"):
        if key in r:
            print(f"{key:>6}: {r[key]}")


if __name__ == "__main__":
    main()
