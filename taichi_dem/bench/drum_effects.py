"""Particle-steps per second of the default rotating drum, per effect set and wall set.

The default drum of ``taichi_dem.scenes.drum`` (928 grains, 33 % fill, R 25 mm x 10 mm,
end walls), settled once with the scene's recipe and cached (see ``cache_dir``), then turned at 30 rpm from that state with Table 1's
coefficients and each effect set of the bed benchmark (the same rows, zeroed
ones included with --zeroed), timed in turn in each round. Walls: the drum with its two flat end walls,
the same grains with the end walls replaced by a periodic axis, and with --mesh the scene's
64-flat closed mesh drum (``wall="mesh"``, settled in it and cached the same way; its lists
are grown in a 2000-step warm-up first: what a mesh wall costs). The
figure is the median over repeats of (grains x steps) / wall seconds,
compilation excluded.

    taichi-dem bench drum
    taichi-dem bench drum --zeroed --repeats 7
    taichi-dem bench drum --mesh --repeats 7     # + the mesh drum
"""
import dataclasses
import os

import numpy as np

import taichi_dem as td
from ..scenes import drum as drum_scene

from ..walls.mesh_shapes import cylinder
from . import cache_dir, dense_bed
from ..core.arguments import positive_int


def settled_drum(wall: str = "analytic"):
    """Positions and radii of the default drum after the scene's settling (cached), in the
    analytic drum or (``wall="mesh"``) in the scene's 64-flat mesh drum."""
    path = os.path.join(cache_dir(), "drum_default.npz" if wall == "analytic" else "drum_mesh64.npz")
    if os.path.exists(path):
        saved = np.load(path)
        return saved["position"], saved["radius"]
    a = drum_scene.DrumOptions(wall=wall, out=os.path.join(cache_dir(), "drum_mesh"))
    sim, _, _, _ = drum_scene.build(a)
    sim.step(int(round(a.settle / sim.dt)))
    snap = sim.snapshot()
    np.savez(path + ".tmp.npz", position=snap["position"], radius=snap["radius"])
    os.replace(path + ".tmp.npz", path)
    return snap["position"], snap["radius"]


def make_sim(position, radius, mat, effects, walls):
    """The default drum turning at the scene's speed: ``walls`` "end walls" (the analytic drum),
    "periodic" (its shell, a periodic axis) or "mesh" (the scene's 64-flat closed mesh drum)."""
    a = drum_scene.DrumOptions()
    drum = td.Drum(center=(0.0, 0.0, 0.0), axis=drum_scene.AXIS, radius=a.drum_radius,
                   length=a.length, angular_velocity=a.angular_velocity, end_walls=walls == "end walls")
    periodic = {"y": (-a.length / 2, a.length / 2)} if walls == "periodic" else None
    dt = td.dt_fraction(mat, a.dt_fraction, radius=float(radius.min()))
    effects = dataclasses.replace(effects, gravity=drum_scene.GRAVITY)
    sim = td.Simulation(mat, effects, dt=dt, periodic=periodic)
    if walls == "mesh":
        vertices, faces = cylinder(a.drum_radius, a.length, a.segments, axis=drum_scene.AXIS)
        sim.add_wall(td.MeshWall(vertices, faces, axis=drum_scene.AXIS, angular_velocity=a.angular_velocity))
    else:
        sim.add_wall(drum)
    sim.add_particles(position, radius=radius)
    return sim


def add_arguments(p):
    p.add_argument("--repeats", type=positive_int, default=5)
    p.add_argument("--steps", type=positive_int, default=2000, help="steps per repeat")
    p.add_argument("--zeroed", action="store_true",
                   help="also run the effects compiled in with zero coefficients")
    p.add_argument("--threads", type=positive_int, default=None, help="CPU threads (default: all)")
    p.add_argument("--mesh", action="store_true", help="also the same grains in the 64-flat mesh drum")


def run(args):
    td.init(threads=args.threads)
    mat = td.Material()
    position, radius = settled_drum()
    runs = [(name, fx, mat) for name, fx in dense_bed.EFFECT_SETS.items()]
    if args.zeroed:
        runs += [(name, fx, dataclasses.replace(mat, **zero)) for name, (fx, zero) in dense_bed.ZEROED.items()]
    print(f"| walls | effects | contacts/grain | pool MiB | particle-steps/s (median of {args.repeats}) | "
          f"speed / same-physics row |")
    print("|---|---|---|---|---|---|")
    labels = {"end walls": "shell + end walls", "periodic": "shell, periodic axis",
              "mesh": "64-flat mesh drum (closed)"}
    for kind in ("end walls", "periodic") + ("mesh",) * bool(getattr(args, "mesh", False)):
        walls = labels[kind]
        grains = (position, radius) if kind != "mesh" else settled_drum("mesh")
        sims = [make_sim(*grains, material, fx, kind) for _, fx, material in runs]
        names = [r[0] for r in runs]
        results = dense_bed.interleaved_rates(sims, args.steps, args.repeats,
                                              warmup=2000 if kind == "mesh" else 20)
        ratios = dense_bed.ratio_column(names, results, dense_bed.SAME_AS)
        for name, sim, (rate, _), ratio in zip(names, sims, results, ratios):
            n = sim.n_particles
            z = 2 * sim.touching_pairs() / n
            mib = sim.pool.bytes_per_grain() * n / 2**20
            print(f"| {walls} | {name} | {z:.2f} | {mib:.2f} | {rate:.3e} | {ratio} |", flush=True)
