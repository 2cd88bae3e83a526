"""Taichi initialisation: one place that picks the architecture.

``taichi_dem.init(arch="gpu")`` before building a simulation selects the GPU;
otherwise the first simulation initialises Taichi on the architecture named
by the environment variable ``TAICHI_DEM_ARCH`` (default ``cpu``), so scene
scripts run unchanged on either. ``TAICHI_DEM_THREADS`` caps the CPU threads the
same way (a sweep gives each of its simulations its share of the cores so); by
default there is one thread per CPU this process may use (:func:`taichi_dem.core.cpus.usable_cpus`: the
affinity mask and a cgroup CPU quota), not one per CPU of the machine.
"""
from __future__ import annotations

import ctypes.util
import os
import warnings

import taichi as ti

from . import taichi_frontend
from .cpus import usable_cpus

taichi_frontend.install()     # before any kernel is built: the same kernels, built faster

# On the CPU, scenes of at most this many grains run their loops on one thread:
# each parallel loop costs 40-100 us to hand to the thread pool, and on the 2-core
# machine this was written on a second thread bought nothing below ~10 000 grains
# (serial / parallel speed: 928-grain drum 2.0, 2 000-grain bed 1.00, 10 000 1.00-1.03,
# 50 000 0.8-1.0). With more threads than that, only tiny scenes stay serial.
SERIAL_BELOW_FEW_THREADS = 4096     # up to 2 CPU threads
SERIAL_BELOW_MANY_THREADS = 512     # more CPU threads (not measured: the old threshold)

# On the CPU, scenes of at least this many grains step on one worker per thread
# (taichi_dem.core.workers). The workers meet at a spinning barrier (0.2-0.35 us a meeting
# here), so with the grains in cell order small scenes gain too: two workers against one
# stepped 1.4x faster in turning drums of 81 and 162 grains, 1.7x in one of 267 and 1.7-1.8x
# in settled beds of 300 and 450 (none at 40). A team's step kernel, which also builds the
# lists, takes 1-1.5 s longer to compile (5 s on an empty cache), paid back in a 267-grain
# drum within 10^5 steps; below 256 grains the one-worker kernel is kept.
WORKERS_FROM = 256

ARCHS = {"cpu": "cpu", "gpu": "gpu", "cuda": "cuda", "vulkan": "vulkan", "metal": "metal"}

_chosen = None   # (Taichi program, CPU threads, where that number came from) of the last init()


def is_initialized() -> bool:
    return ti.lang.impl.get_runtime().prog is not None


def init(arch: str | None = None, threads: int | None = None, debug: bool = False, **kwargs):
    """Initialise Taichi for taichi_dem.

    Args:
        arch: one of ``cpu``, ``gpu``, ``cuda``, ``vulkan``, ``metal``
            (default: ``$TAICHI_DEM_ARCH`` or ``cpu``).
        threads: CPU threads (default: ``$TAICHI_DEM_THREADS``, else one per CPU this process
            may use: :func:`usable_cpus`; runs are reproducible at any thread count).
        debug: Taichi's bounds-checking debug mode.
        kwargs: passed on to ``ti.init``.
    """
    name = arch or os.environ.get("TAICHI_DEM_ARCH", "cpu")
    if name not in ARCHS:
        raise ValueError(f"arch must be one of {tuple(ARCHS)}, got {name!r}")
    if name == "gpu" and not gpu_runtime_present():
        # Taichi 1.7 crashes the process (SIGSEGV) asking for a GPU where neither runtime exists
        warnings.warn("arch='gpu': no CUDA driver and no Vulkan loader on this machine; running on the CPU",
                      RuntimeWarning, stacklevel=2)
        name = "cpu"
    # cfg_optimization: Taichi's store-to-load forwarding over a whole kernel took 65 % of
    # compiling the step kernels (the default drum's first step: 23 s cold, 6.7 s without it)
    # and the kernels stepped as fast without it (LLVM forwards what matters); with fast math
    # off neither changes a bit
    options = dict(arch=getattr(ti, ARCHS[name]), debug=debug, log_level=ti.WARN,
                   fast_math=fast_math_requested(), cfg_optimization=False)
    global _chosen
    if threads is not None:
        chosen = (int(threads), f"td.init(threads={int(threads)})")
    elif os.environ.get("TAICHI_DEM_THREADS"):
        threads = os.environ["TAICHI_DEM_THREADS"]
        if not threads.isdigit() or int(threads) < 1:
            raise ValueError(f"TAICHI_DEM_THREADS must be a whole number >= 1, got {threads!r}")
        chosen = (int(threads), f"TAICHI_DEM_THREADS={int(threads)}")
    else:   # Taichi's own default is every CPU of the machine
        usable = usable_cpus()
        chosen = (usable.count, f"from {usable.source}")
    options["cpu_max_num_threads"] = chosen[0]
    options.update(kwargs)
    _chosen = None
    ti.init(**options)
    threads = options["cpu_max_num_threads"]
    _chosen = (id(ti.lang.impl.get_runtime().prog), threads,
               chosen[1] if threads == chosen[0] else f"cpu_max_num_threads={threads} passed to td.init")


def _chosen_here():
    """What :func:`init` chose, if the runtime in use is the one it initialised."""
    if _chosen is not None and _chosen[0] == id(ti.lang.impl.get_runtime().prog) \
            and _chosen[1] == ti.lang.impl.current_cfg().cpu_max_num_threads:
        return _chosen[1:]
    return None


def fast_math_requested() -> bool:
    """Whether ``TAICHI_DEM_FAST_MATH=1`` asks for Taichi's fast math (default: off).

    Off, every kernel's floating-point arithmetic is IEEE-754 as written: no reassociation
    and no fused multiply-add contraction (Taichi's ``fast_math=False`` sets LLVM's strict
    FP options). On, LLVM may split a grain's sum over its listed pairs into vector
    partial sums, so the bits depend on which non-touching candidates the neighbour
    lists hold (when they were rebuilt) and on the CPU's vector width: a resumed run or
    another skin then no longer follows the same trajectory bit for bit."""
    value = os.environ.get("TAICHI_DEM_FAST_MATH", "0")
    if value not in ("0", "1"):
        raise ValueError(f"TAICHI_DEM_FAST_MATH must be 0 or 1, got {value!r}")
    return value == "1"


def gpu_runtime_present() -> bool:
    """Whether a CUDA driver or a Vulkan loader library is installed (what arch='gpu' can use)."""
    return any(ctypes.util.find_library(lib) for lib in ("cuda", "vulkan", "MoltenVK", "Metal"))


def on_cpu() -> bool:
    """Whether Taichi runs on the CPU."""
    return ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)


def cpu_threads() -> int:
    """CPU threads worth using: Taichi's, as :func:`init` chose them; where Taichi was
    initialised without it (``ti.init`` straight, whose default is every CPU of the machine),
    no more than :func:`usable_cpus`."""
    threads = ti.lang.impl.current_cfg().cpu_max_num_threads
    if _chosen_here():
        return threads
    usable = usable_cpus().count
    return min(threads, usable) if threads else usable


def threads_source() -> str:
    """Where :func:`cpu_threads` came from, in words (for ``taichi-dem info``)."""
    chosen = _chosen_here()
    if chosen:
        return chosen[1]
    threads = ti.lang.impl.current_cfg().cpu_max_num_threads
    return f"ti.init's {threads}, no more than {usable_cpus().source}"


def serial_below() -> int:
    """Largest grain count whose loops run serially on the current architecture (0 off the CPU)."""
    if not on_cpu():
        return 0
    return SERIAL_BELOW_FEW_THREADS if cpu_threads() <= 2 else SERIAL_BELOW_MANY_THREADS


def ensure_initialized():
    """Initialise with the defaults unless the user already did."""
    if not is_initialized():
        init()
