"""A small rotating drum on the architecture named on the command line; writes its state.

Run by tests/test_gpu_path.py in a fresh process per architecture (Taichi has one
architecture per process):  python tests/gpu_path_run.py ARCH OUT.npz
"""
import sys

import numpy as np
import taichi as ti

import taichi_dem as td
from taichi_dem.fill import fill_drum, radii

arch, out = sys.argv[1], sys.argv[2]
# fast_math=False: IEEE arithmetic in source order on both. Taichi's default (fast_math=True)
# lets LLVM reassociate f64 arithmetic on the CPU (`fmul reassoc ninf nsz`), which lavapipe does
# not; the 1-ulp differences (first at step ~5000 of this run) grow chaotically to 1.6 mm and
# 0.17 m/s by the end. With it, the two runs agree to the bit.
td.init(arch=arch, threads=1 if arch == "cpu" else None, fast_math=False)
mat = td.Material()
fx = td.Effects(tangential=True, rolling="sds", gravity=(0.0, 0.0, -9.81))
drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.012, length=0.006, angular_velocity=0.0)
r = radii(120, mat.radius, spread=0.1, seed=3)
# grains in cell order from the first step on both; re-sorting during the run is CPU-only
sim = td.Simulation(td.timestep.settling_material(mat), fx, dt=td.dt_fraction(mat, 20, radius=float(r.min())),
                    sort_every=10**9)
wall = sim.add_wall(drum)
sim.add_particles(fill_drum(drum, r, (0.0, 0.0, -9.81), seed=3), radius=r)
sim.step(int(0.2 / sim.dt))                 # settle for 200 ms (at 80 ms the lattice is still collapsing)
sim.set_material(mat)
sim.set_drum_speed(wall, np.pi)              # 30 rpm
sim.step(int(0.04 / sim.dt))                # turn for 40 ms
snap = sim.snapshot()
np.savez(out, arch=ti.lang.impl.current_cfg().arch.name, touching=sim.touching_pairs(),
         rebuilds=sim.rebuilds, **{k: snap[k] for k in ("position", "velocity", "angular_velocity")})
