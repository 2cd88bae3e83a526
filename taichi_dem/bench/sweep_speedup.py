"""What a local Dask sweep buys: the same points on 2 workers, on 1 worker, and one after
another in one process (the old way), timed alternately, wall seconds per sweep.

The points are the small periodic drum of the sweep tests (~270 grains, 2 s of rotation),
at ``--points`` speeds; each sweep starts from an empty output folder, and Taichi's
kernel cache is warm (a first, untimed sweep fills it).

    taichi-dem bench sweep --points 4 --repeats 3
"""
import os
import statistics
import tempfile
import time

from ..core.arguments import positive_int

OPTIONS = dict(drum_radius=0.015, length=0.008, periodic=True, settle=0.2, duration=2.0, fps=20.0)


def spec(n_points: int) -> dict:
    return {"scene": "drum", "options": OPTIONS, "grid": {"rpm": [5.0 + 5.0 * k for k in range(n_points)]}}


def sweep_seconds(n_points, workers, work) -> float:
    from ..sweep import run
    out = tempfile.mkdtemp(dir=work)
    t0 = time.perf_counter()
    summary = run(spec(n_points), out, workers=workers, threads=1, progress=False, plot=False)
    seconds = time.perf_counter() - t0
    if summary["failed"]:
        raise RuntimeError(f"{summary['failed']} points failed: see {out}/results.csv")
    return seconds


def in_one_process_seconds(n_points, work) -> float:
    """The points one after another in one Python process (each a new simulation)."""
    import subprocess
    import sys
    code = ("import sys, taichi_dem as td; td.init(threads=1)\n"
            "from taichi_dem.scenes import drum\n"
            f"for rpm in {spec(n_points)['grid']['rpm']!r}:\n"
            f"    drum.run(drum.DrumOptions(rpm=rpm, frames=False, movie=False, quiet=True, checkpoint_every=0, "
            f"out=sys.argv[1] + '/%g' % rpm, **{OPTIONS!r}))\n")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code, tempfile.mkdtemp(dir=work)], check=True, capture_output=True)
    return time.perf_counter() - t0


def add_arguments(p):
    p.add_argument("--points", type=positive_int, default=4, help="points in the sweep (default 4)")
    p.add_argument("--repeats", type=positive_int, default=3, help="alternating repeats (default 3)")


def run(args):
    with tempfile.TemporaryDirectory() as work:
        sweep_seconds(args.points, 2, work)                # fills the kernel cache; not timed
        times = {"2 workers": [], "1 worker": [], "one process, one after another": []}
        for _ in range(args.repeats):
            times["2 workers"].append(sweep_seconds(args.points, 2, work))
            times["1 worker"].append(sweep_seconds(args.points, 1, work))
            times["one process, one after another"].append(in_one_process_seconds(args.points, work))
    base = statistics.median(times["2 workers"])
    print(f"{args.points} drum points, {os.cpu_count()} CPUs, median of {args.repeats} alternating repeats\n")
    print("| how | wall s (median) | all runs | 2 workers' speed-up over it |")
    print("|---|---|---|---|")
    for how, t in times.items():
        print(f"| {how} | {statistics.median(t):.1f} | {', '.join(f'{x:.1f}' for x in t)} | "
              f"{statistics.median(t) / base:.2f} |")
