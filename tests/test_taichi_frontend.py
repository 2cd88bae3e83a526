"""taichi_dem.core.taichi_frontend: Taichi's front end without its two costs builds the same
kernels (the same offline-cache keys, which hash the whole IR, and the same bits), and a
kernel that does not compile is still reported at its file, line and source."""
import os
import subprocess
import sys

import pytest
import taichi as ti

from taichi_dem.core import taichi_frontend

# a small drum of 270 grains (a team of CPU workers where there are two threads): a turning
# shell with end walls, the full model; prints whether the front end was installed, then the
# state's hash
RUN = """
import hashlib, sys
import numpy as np
import taichi_dem as td
from taichi_dem.core import taichi_frontend
from taichi_dem.scenes.fill import fill_drum, radii
td.init(offline_cache_file_path=sys.argv[1])
mat = td.Material()
drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.015, length=0.008, angular_velocity=3.0)
sim = td.Simulation(mat, td.Effects(rolling="sds", twisting="sds"))
sim.add_wall(drum)
r = radii(270, mat.radius, spread=0.1, seed=1)
sim.add_particles(fill_drum(drum, r, (0.0, 0.0, -9.81), seed=1), radius=r)
sim.step(200)
s = sim.snapshot()
digest = hashlib.sha256(b"".join(np.ascontiguousarray(s[k]).tobytes()
                                 for k in ("position", "velocity", "angular_velocity"))).hexdigest()
print("installed", taichi_frontend._installed, "state", digest)
"""


def kernels_in(cache):
    return {name for name in os.listdir(cache) if name.endswith(".tic")}


def run(cache, front_end: bool):
    env = dict(os.environ, TAICHI_DEM_TAICHI_FRONTEND="1" if front_end else "0")
    proc = subprocess.run([sys.executable, "-c", RUN, str(cache)], capture_output=True, text=True, timeout=600,
                          env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("installed")][-1].split()
    return line[1] == "True", line[3]


@pytest.mark.skipif(not taichi_frontend.applies(), reason="Taichi's own front end here (another version)")
def test_the_front_end_builds_the_kernels_taichi_builds_to_the_bit(tmp_path):
    installed, state = run(tmp_path, front_end=False)
    assert not installed
    compiled = kernels_in(tmp_path)
    # the step kernel, the look-up of the fields' memory, and the barrier probe (a team) or the
    # host rebuild (one worker): the run compiled them
    assert len(compiled) >= 3
    installed_again, state_again = run(tmp_path, front_end=True)
    assert installed_again
    # each kernel's key hashes its IR: the second run found every kernel it built cached
    assert kernels_in(tmp_path) == compiled
    assert state_again == state


def test_a_kernel_that_does_not_compile_is_reported_at_its_file_line_and_source():
    @ti.func
    def broken(x):
        return x + undefined_name  # noqa: F821   (the line the error names)

    @ti.kernel
    def kernel() -> ti.i32:
        return broken(1)

    with open(__file__) as f:
        line = next(k for k, text in enumerate(f, 1) if "undefined_name  # noqa" in text)
    with pytest.raises(ti.TaichiCompilationError) as error:
        kernel()
    message = str(error.value)
    assert f'File "{__file__}", line {line}, in broken' in message
    assert "return x + undefined_name" in message and "^^^^^^^^^^^^^^" in message
    assert "undefined_name" in message.splitlines()[-1]     # what is wrong: the name Taichi does not know
