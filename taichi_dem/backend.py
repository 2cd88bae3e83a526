"""Taichi initialisation: one place that picks the architecture.

``taichi_dem.init(arch="gpu")`` before building a simulation selects the GPU;
otherwise the first simulation initialises Taichi on the architecture named
by the environment variable ``TAICHI_DEM_ARCH`` (default ``cpu``), so scene
scripts run unchanged on either.
"""
from __future__ import annotations

import os

import taichi as ti

# Scenes of at most this many grains run their loops on one thread: waking the
# CPU thread pool costs 20-100 us a loop on a 2-core machine, more than the work
# of a few hundred grains (10 grains: 187 -> 34 us a step).
SERIAL_BELOW = 512

ARCHS = {"cpu": "cpu", "gpu": "gpu", "cuda": "cuda", "vulkan": "vulkan", "metal": "metal"}


def is_initialized() -> bool:
    return ti.lang.impl.get_runtime().prog is not None


def init(arch: str | None = None, threads: int | None = None, debug: bool = False, **kwargs):
    """Initialise Taichi for taichi_dem.

    Args:
        arch: one of ``cpu``, ``gpu``, ``cuda``, ``vulkan``, ``metal``
            (default: ``$TAICHI_DEM_ARCH`` or ``cpu``).
        threads: CPU threads (``1`` gives bit-reproducible runs; default: all cores).
        debug: Taichi's bounds-checking debug mode.
        kwargs: passed on to ``ti.init``.
    """
    name = arch or os.environ.get("TAICHI_DEM_ARCH", "cpu")
    if name not in ARCHS:
        raise ValueError(f"arch must be one of {tuple(ARCHS)}, got {name!r}")
    options = dict(arch=getattr(ti, ARCHS[name]), debug=debug, log_level=ti.WARN)
    if threads is not None:
        options["cpu_max_num_threads"] = int(threads)
    options.update(kwargs)
    ti.init(**options)


def ensure_initialized():
    """Initialise with the defaults unless the user already did."""
    if not is_initialized():
        init()
