"""Test set-up: Taichi on the CPU, a fresh runtime for each test, with kernel bounds checks off.

``TAICHI_DEM_ARCH=gpu pytest`` runs the same tests on a GPU. The tests run in one process per
core (pytest-xdist, ``-n auto`` in pyproject.toml; ``-n 0`` runs them in this process): most of
a test's time is compiling its simulation's kernels, which uses one core.
"""
import os

import pytest
import taichi as ti

import taichi_dem as td
from taichi_dem.core import backend
from taichi_dem.core.cpus import usable_cpus


# kernels of the whole suite: past Taichi's default cap of 100 MB, each run would compile again
# what the last one dropped from its cache
KERNEL_CACHE_BYTES = 1 << 30


def pytest_configure(config):
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker:
        # a kernel cache of its own per test process: Taichi waits at most 0.2 s for the lock of
        # a shared one, so processes that start or end together would run without it
        os.environ.setdefault("TI_OFFLINE_CACHE_FILE_PATH", os.path.join(
            os.path.expanduser("~"), ".cache", "taichi", f"ticache-tests-{worker}"))
        # two threads each (the multi-worker tests need two), not all cores in every process
        os.environ.setdefault("TAICHI_DEM_THREADS", str(min(2, usable_cpus().count)))
    os.environ.setdefault("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", str(KERNEL_CACHE_BYTES))
    if not backend.is_initialized():
        td.init()


_untouched = None       # the Taichi program this file last started, while nothing has used it


def _still_untouched() -> bool:
    """Whether the runtime is the one started here and holds nothing yet: no field tree made, no
    kernel launched (a test that only checks arguments or works in numpy leaves it so)."""
    runtime = ti.lang.impl.get_runtime()
    return (runtime.prog is not None and runtime.prog is _untouched and not runtime.materialized
            and runtime.prog.get_snode_tree_size() == 0 and ti.lang.impl.root.empty
            and all(b is ti.lang.impl._root_fb for b in runtime.unfinalized_fields_builder))


@pytest.fixture(autouse=True)
def _fresh_taichi():
    """Each test starts on a Taichi runtime of its own, and its simulations are destroyed after
    it. Taichi's offline cache keys a kernel by the numbers its fields have in the runtime, so
    on a fresh runtime a test finds its kernels cached whichever tests ran before it in its
    process; and the CPU runtime holds at most 512 field trees at once (a session of this size
    would pass that, silently corrupting the runtime, if simulations were kept). A runtime that
    the last test left as it was started is fresh already (starting one takes 0.2-0.3 s)."""
    global _untouched
    if not _still_untouched():
        td.init()
        _untouched = ti.lang.impl.get_runtime().prog
    yield
    from taichi_dem.engine.simulation import destroy_all
    destroy_all()
