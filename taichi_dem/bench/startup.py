"""Time to the first step of the default drum (kernel compilation), cold and warm.

Cold: Taichi's offline cache points at an empty folder, so every kernel is
compiled. Warm: the same folder again, so kernels come from the cache. Each
figure is measured in a fresh Python process (import, build, first step).

    taichi-dem bench startup --repeats 3
"""
import statistics
import subprocess
import sys
import tempfile

from ..core.arguments import positive_int

PROBE = r"""
import time
t0 = time.perf_counter()
import sys
import taichi_dem as td
td.init(offline_cache_file_path=sys.argv[1])
from taichi_dem.scenes import drum
sim = drum.build(drum.DrumOptions(quiet=True))[0]
sim.step(1)
t1 = time.perf_counter()
print(f"{t1 - t0:.3f}")
"""


def first_step_seconds(cache):
    out = subprocess.run([sys.executable, "-c", PROBE, cache], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return float(out.stdout.strip().splitlines()[-1])


def add_arguments(p):
    p.add_argument("--repeats", type=positive_int, default=3)


def run(a):
    cold, warm = [], []
    for _ in range(a.repeats):
        with tempfile.TemporaryDirectory() as cache:
            cold.append(first_step_seconds(cache))
            warm.append(first_step_seconds(cache))
    print(f"time to the first step of the default drum (import + build + compile + 1 step), "
          f"median of {a.repeats}:")
    print(f"  cold offline cache: {statistics.median(cold):.2f} s  ({', '.join(f'{x:.2f}' for x in cold)})")
    print(f"  warm offline cache: {statistics.median(warm):.2f} s  ({', '.join(f'{x:.2f}' for x in warm)})")
