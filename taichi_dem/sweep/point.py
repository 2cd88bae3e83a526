"""One point of a sweep, run in a process of its own.

A Dask task calls :func:`run_in_process`, which starts ``python -m taichi_dem.sweep.point``
with the point on standard input and waits for it. A process per point gives every
simulation a fresh Taichi runtime with its own share of the cores
(``TAICHI_DEM_THREADS``), returns all its memory when it ends however many points a
worker runs, and turns a crash of the simulation into a failed row instead of a lost
worker. The process writes its result to ``result.json`` in the point's folder.
"""
from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import time
import traceback

#: Taichi's kernel cache for sweeps: shared by every point (compiled once per variant),
#: with room for the many variants a sweep compiles (Taichi's default cap is 100 MB).
OFFLINE_CACHE_BYTES = 1 << 30


def run_in_process(scene: str, params: dict, point_id: str, out: str, threads: int | None = None,
                   timeout: float | None = None) -> dict:
    """Run one point in a new Python process; return its row (never raises for the point's
    own failure: that is a row with ``status = "failed"`` and the ``error``)."""
    os.makedirs(out, exist_ok=True)
    result_path = os.path.join(out, "result.json")
    if os.path.exists(result_path):
        os.remove(result_path)
    env = dict(os.environ, ENABLE_TAICHI_HEADER_PRINT="false")
    env.setdefault("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", str(OFFLINE_CACHE_BYTES))
    if threads:
        env["TAICHI_DEM_THREADS"] = str(int(threads))
    request = json.dumps({"scene": scene, "params": params, "out": out})
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "taichi_dem.sweep.point"], input=request, text=True,
                              capture_output=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        return failed(point_id, params, f"TimeoutExpired: the point ran past --timeout {timeout} s",
                      time.perf_counter() - t0)
    wall = time.perf_counter() - t0
    with open(os.path.join(out, "point.log"), "w") as f:
        f.write(proc.stdout + proc.stderr)
    if not os.path.exists(result_path):
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        return failed(point_id, params, f"the point's process ended with exit code {proc.returncode} and no "
                      f"result: {' | '.join(tail)}", wall)
    with open(result_path) as f:
        row = json.load(f)
    row.update(point=point_id, wall_s=wall)
    return row


def failed(point_id: str, params: dict, error: str, wall: float) -> dict:
    return {"point": point_id, **params, "status": "failed", "error": error, "wall_s": wall}


def versions() -> dict:
    """The versions a row was computed with: taichi_dem, Taichi, and the git commit of the
    source tree when taichi_dem runs from one."""
    from importlib.metadata import PackageNotFoundError, version
    out = {}
    for package, column in (("taichi_dem", "taichi_dem_version"), ("taichi", "taichi_version")):
        try:
            out[column] = version(package)
        except PackageNotFoundError:
            out[column] = ""
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))      # .../taichi_dem
    out["git_commit"] = ""
    try:
        top = subprocess.run(["git", "-C", package, "rev-parse", "--show-toplevel"], capture_output=True,
                             text=True, timeout=10)
        # only a checkout of taichi_dem itself (an install inside another repository has none)
        if top.returncode == 0 and os.path.isfile(os.path.join(top.stdout.strip(), "taichi_dem", "__init__.py")) \
                and os.path.samefile(os.path.join(top.stdout.strip(), "taichi_dem"), package):
            commit = subprocess.run(["git", "-C", package, "describe", "--always", "--dirty", "--abbrev=12"],
                                    capture_output=True, text=True, timeout=10)
            out["git_commit"] = commit.stdout.strip() if commit.returncode == 0 else ""
    except (OSError, subprocess.TimeoutExpired):
        pass
    return out


def run_here(scene: str, params: dict, out: str) -> dict:
    """Run one point in this process: the scene with the point's options and material, then
    its metrics. The NPZ snapshots the drum's time-averaged angle needs are kept only
    when the spec asked for snapshots."""
    from .spec import SCENES, build_options, make_point
    module = SCENES[scene][0]
    point = make_point(scene, params)
    o, material = build_options(scene, point, out)
    asked_snapshots = getattr(o, "snapshots", None)
    if asked_snapshots is False:                          # the time-averaged angle reads them
        o = dataclasses.replace(o, snapshots=True)
    try:
        result = module.run(o, material=material)
    finally:
        if asked_snapshots is False:
            shutil.rmtree(os.path.join(out, "snapshots"), ignore_errors=True)
    return {**params, "status": "done", "error": "", **module.metrics(result)}


def main():
    """Entry of the point's process: the request on standard input, the row in result.json."""
    from ..io.atomic import write_text
    request = json.load(sys.stdin)
    out = request["out"]
    try:
        row = run_here(request["scene"], request["params"], out)
    except Exception as e:                    # the point failed: record why, the sweep goes on
        traceback.print_exc()
        row = {**request["params"], "status": "failed", "error": f"{type(e).__name__}: {e}"}
    row.update(versions())
    write_text(os.path.join(out, "result.json"), json.dumps(row, default=float))


if __name__ == "__main__":
    main()
