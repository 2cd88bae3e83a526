"""Benchmarks and the accuracy-cost study. Each module has ``add_arguments(parser)`` and
``run(args)``; ``taichi-dem bench NAME`` and ``taichi-dem study`` call them.

They print figures; no test asserts a speed. Settled starting states are cached in
``$TAICHI_DEM_CACHE`` (default ``~/.cache/taichi_dem``), so a rerun skips the settling.
"""
import os


def cache_dir() -> str:
    """Folder for cached settled beds and drums (made on first use)."""
    path = os.environ.get("TAICHI_DEM_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "taichi_dem")
    os.makedirs(path, exist_ok=True)
    return path
