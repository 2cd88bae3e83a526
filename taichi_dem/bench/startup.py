"""Time to the first step of the default drum (kernel compilation), cold and warm.

Cold: Taichi's offline cache points at an empty folder, so every kernel is
compiled. Warm: the same folder again, so kernels come from the cache. Each
figure is measured in a fresh Python process: import, build, first step; then
the first re-sort of the grains (``sort_every``'s first renewal, which compiles
what a renewal uses); then a second default drum built in the same process, to
its first step (what each further simulation of a sweep or a test pays: its
fields are new, so its kernels are compiled again).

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
sim._sort(always=True)
t2 = time.perf_counter()
second = drum.build(drum.DrumOptions(quiet=True))[0]
second.step(1)
t3 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {t3 - t2:.3f}")
"""


def first_step_seconds(cache):
    out = subprocess.run([sys.executable, "-c", PROBE, cache], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return [float(x) for x in out.stdout.strip().splitlines()[-1].split()]


def add_arguments(p):
    p.add_argument("--repeats", type=positive_int, default=3)


def run(a):
    cold, warm = [], []
    for _ in range(a.repeats):
        with tempfile.TemporaryDirectory() as cache:
            cold.append(first_step_seconds(cache))
            warm.append(first_step_seconds(cache))
    print(f"the default drum, median of {a.repeats} (each figure a fresh process):\n")
    print("| kernel cache | import + build + first step [s] | first re-sort [s] | a second drum, build + first step [s] |")
    print("|---|---|---|---|")
    for name, runs in (("cold", cold), ("warm", warm)):
        cells = [f"{statistics.median(col):.2f} ({', '.join(f'{x:.2f}' for x in col)})" for col in zip(*runs)]
        print(f"| {name} | " + " | ".join(cells) + " |")
