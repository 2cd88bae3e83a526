"""Where a sweep's points run: a Dask cluster, local by default or one given by address.

Locally, a ``LocalCluster`` of ``workers`` workers that run one point at a time each,
every point a process with ``threads`` Taichi threads, ``workers x threads`` no more
than the cores this process may use. With ``--scheduler ADDRESS`` the points go to an
existing Dask cluster (one started by ``dask scheduler`` / ``dask worker``, or by
dask-jobqueue on SLURM); each point then uses ``threads`` threads (default 1: a Dask
worker runs as many points at once as it has threads).
"""
from __future__ import annotations

import contextlib
import logging
import warnings

from ..core.cpus import usable_cpus


def usable_cores() -> int:
    """The CPUs this process may use (its affinity mask and cgroup CPU quota), as Taichi's
    threads count them: :func:`taichi_dem.core.cpus.usable_cpus`."""
    return usable_cpus().count


def local_layout(n_points: int, workers: int | None = None, threads: int | None = None) -> tuple[int, int]:
    """``(workers, Taichi threads per point)`` for a local sweep of ``n_points`` points:
    as many workers as points and cores allow, the cores shared out between them."""
    cores = usable_cores()
    for name, value in (("workers", workers), ("threads", threads)):
        if value is not None and (not isinstance(value, int) or value < 1):
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if workers is None:
        workers = max(1, min(n_points, cores // (threads or 1)))
    if threads is None:
        threads = max(1, cores // workers)
    if workers * threads > cores:
        warnings.warn(f"{workers} workers x {threads} threads oversubscribe the {cores} usable cores",
                      RuntimeWarning, stacklevel=3)
    return workers, threads


@contextlib.contextmanager
def connect(n_points: int, scheduler: str | None = None, workers: int | None = None, threads: int | None = None):
    """Yield ``(client, threads per point, description)``; the local cluster goes with the block."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ImportError("sweeps run on Dask: pip install 'taichi_dem[sweep]'") from None
    if scheduler:
        with Client(scheduler) as client:
            yield client, threads or 1, f"Dask scheduler {scheduler}"
        return
    workers, threads = local_layout(n_points, workers, threads)
    # the workers only wait on their points' processes: threads of this process are enough
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client, threads, f"local Dask cluster: {workers} workers x {threads} Taichi threads"
