"""A small run on the architecture named on the command line; writes its state.

Run by tests/test_gpu_path.py in a fresh process per architecture (Taichi has one
architecture per process):  python tests/gpu_path_run.py ARCH OUT.npz [drum|pile|mesh]

* drum: a small rotating drum (settled, then turned);
* mesh: the same drum as a turning triangle mesh, with 60 grains (the grain-mesh lists
  rebuilt on the device);
* pile: a hard-compressed polydisperse pile whose contact pool starts with one slot per
  grain and must grow twice during the run (on a GPU: lists that no longer fit, found by
  a rebuild on the device, then grown by the host from the lists saved before it).
"""
import sys

import numpy as np
import taichi as ti

import taichi_dem as td
from taichi_dem.scenes.fill import fill_drum, radii

arch, out = sys.argv[1], sys.argv[2]
scene = sys.argv[3] if len(sys.argv) > 3 else "drum"
# fast_math=False: IEEE arithmetic in source order on both. Taichi's default (fast_math=True)
# lets LLVM reassociate f64 arithmetic on the CPU (`fmul reassoc ninf nsz`), which lavapipe does
# not; the 1-ulp differences (first at step ~5000 of the drum at t_c / 20) grow chaotically to
# 1.6 mm and 0.17 m/s by the end. With it, the two runs agree to the bit.
td.init(arch=arch, threads=1 if arch == "cpu" else None, fast_math=False)
def pile():
    mat = td.Material()
    rng = np.random.default_rng(4)
    n, side = 300, 0.0155
    rad = rng.uniform(0.5e-3, 1.5e-3, n)
    m = 5                                                     # 25 a layer, 3.1 mm apart
    idx = np.stack(np.meshgrid(np.arange(m), np.arange(m), np.arange(n // m**2 + 1), indexing="ij"),
                   -1).reshape(-1, 3)[:n]
    pos = (idx + 0.5) * side / m + rng.uniform(-0.04e-3, 0.04e-3, (n, 3))
    pos[:, 2] = 1.6e-3 + 3.1e-3 * idx[:, 2]
    sim = td.Simulation(td.model.timestep.settling_material(mat), td.Effects(gravity=(0, 0, -100 * 9.81)),
                        dt=td.dt_fraction(mat, 30, radius=0.5e-3), periodic={"x": (0, side), "y": (0, side)},
                        contacts_per_grain=1, sort_every=10**9)
    sim.add_wall(td.PlaneWall())
    sim.add_particles(pos, velocity=rng.normal(0.0, 0.1, (n, 3)), radius=rad)
    sim.step(1)
    capacity = [sim.pool.capacity]
    for _ in range(12):
        sim.step(500)
        capacity.append(sim.pool.capacity)
    return sim, capacity


if scene == "pile":
    sim, capacity = pile()
    snap = sim.snapshot()
    np.savez(out, arch=ti.lang.impl.current_cfg().arch.name, touching=sim.touching_pairs(), capacity=capacity,
             rebuilds=sim.rebuilds, **{k: snap[k] for k in ("position", "velocity", "angular_velocity")})
    sys.exit(0)

mat = td.Material()
fx = td.Effects(tangential=True, rolling="sds", gravity=(0.0, 0.0, -9.81))
drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.012, length=0.006, angular_velocity=0.0)
r = radii(120 if scene == "drum" else 60, mat.radius, spread=0.1, seed=3)
if scene == "mesh":        # the same drum as a turning 48-segment mesh, with end caps
    from taichi_dem.walls.mesh_shapes import cylinder
    wall_shape = td.MeshWall(*cylinder(drum.radius, drum.length, segments=48, axis=drum.axis), axis=drum.axis)
# grains in cell order from the first step on both; re-sorting during the run is CPU-only
# dt = t_c / 10 for the drum (39 000 steps, of which lavapipe takes most of the test's time),
# t_c / 20 for the mesh drum (at t_c / 10 its 60 grains end with fewer pairs touching)
fraction = 10 if scene == "drum" else 20
sim = td.Simulation(td.model.timestep.settling_material(mat), fx, dt=td.dt_fraction(mat, fraction, radius=float(r.min())),
                    sort_every=10**9)
wall = sim.add_wall(drum if scene == "drum" else wall_shape)
sim.add_particles(fill_drum(drum, r, (0.0, 0.0, -9.81), seed=3), radius=r)
sim.step(int((0.2 if scene == "drum" else 0.1) / sim.dt))   # settle (at 80 ms the 120 are still collapsing)
sim.set_material(mat)
sim.set_drum_speed(wall, np.pi)              # 30 rpm
sim.step(int((0.04 if scene == "drum" else 0.03) / sim.dt))   # turn for 40 (30) ms
snap = sim.snapshot()
np.savez(out, arch=ti.lang.impl.current_cfg().arch.name, touching=sim.touching_pairs(),
         rebuilds=sim.rebuilds, **{k: snap[k] for k in ("position", "velocity", "angular_velocity")})
