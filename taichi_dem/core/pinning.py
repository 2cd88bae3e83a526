"""CPU workers pinned one to a CPU, where a team has a worker for every CPU the process may use.

A team's workers (:mod:`taichi_dem.core.workers`) meet at a spinning barrier twice a step, every
few tens of microseconds, so a worker that does not have a CPU of its own holds up the other at
every meeting. Between launches Taichi's pool threads sleep, and Linux wakes each on a CPU of its
choosing. Runs that pause (a frame or a checkpoint written, another process run, as
``taichi-dem bench lammps`` alternates the codes) stepped much slower free than pinned: on the
2-core VM, the default drum's 3232-step runs, each after a 0.5 s pause, at 1.75e7 pinned against
8.55e6 particle-steps/s free (8 rounds each, alternating, one process), and each after a LAMMPS
run at 1.31e7 against 9.68e6; back to back, without pauses, alike (1.01; the 10 000-grain bed
0.99, and 1.04 after pauses). Which placement made the free runs slow was not traced.

So when a team has as many workers as the process's affinity mask has CPUs (the default thread
count, unless a cgroup quota allows fewer), the threads that run it (Taichi's CPU thread pool:
the busiest threads of a launch that only meets at barriers, by the CPU time each took) are
pinned each to one CPU of the mask. The main thread keeps the whole mask, and so do the
processes it starts. The arithmetic does not change: the same bits. Linux only (elsewhere, and
with ``TAICHI_DEM_PIN_THREADS=0``, the threads stay free). A team with fewer workers than the
mask's CPUs is left free: pinning it to some of them could pile the teams of several processes
(a sweep's) onto the same CPUs.
"""
from __future__ import annotations

import os
import sys
import time

TASKS = "/proc/self/task"
BUSY_SHARE = 0.2        # the least share of the barrier launch a pool thread must have run for
APART = 3.0             # ... and how many times longer than any other thread (but the main one)
ATTEMPTS = 3            # barrier launches tried (other busy processes can blur one)
PROBE_MEETINGS = 10_000     # a first launch, to size the measured one
PROBE_SLOWEST = 0.02        # [s] the probe's longest: slower, the CPUs are busy with others (no pin)
MEASURED_SECONDS = 0.03     # the measured launch's length

pinned_cpus: list[int] | None = None     # the CPUs the current runtime's pool threads are pinned to


def enabled() -> bool:
    return (sys.platform.startswith("linux") and hasattr(os, "sched_setaffinity")
            and os.environ.get("TAICHI_DEM_PIN_THREADS", "1") != "0" and os.path.isdir(TASKS))


def thread_cpu_seconds() -> dict[int, float]:
    """CPU time [s] each thread of this process has run for (Linux: schedstat in ns, else the
    user and system ticks of stat)."""
    ticks = os.sysconf("SC_CLK_TCK")
    out = {}
    for name in os.listdir(TASKS):
        tid = int(name)
        try:
            with open(f"{TASKS}/{name}/schedstat") as f:
                out[tid] = int(f.read().split()[0]) * 1e-9
        except (OSError, ValueError, IndexError):
            try:
                with open(f"{TASKS}/{name}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                out[tid] = (int(fields[11]) + int(fields[12])) / ticks
            except (OSError, ValueError, IndexError):
                continue
        # a thread that ended between the listing and the read is skipped
    return out


def busiest_threads(before: dict, after: dict, elapsed: float, count: int) -> list[int] | None:
    """The ``count`` threads other than the main one that ran longest between the two readings
    of :func:`thread_cpu_seconds`, if each ran for at least BUSY_SHARE of ``elapsed`` [s] and
    APART times as long as the next busiest thread; else None (not told apart)."""
    main = os.getpid()
    ran = sorted(((after[t] - before.get(t, 0.0), t) for t in after if t != main), reverse=True)
    if len(ran) < count or any(seconds < BUSY_SHARE * elapsed for seconds, _ in ran[:count]):
        return None
    if len(ran) > count and ran[count - 1][0] < APART * ran[count][0]:
        return None
    return [t for _, t in ran[:count]]


def pin_team_threads(run_team, workers: int) -> list[int] | None:
    """Pin the threads that run ``run_team(meetings)`` (a launch in which ``workers`` workers only
    meet at barriers) one to each CPU of the affinity mask, where the mask has ``workers`` CPUs.
    Returns the CPUs, in the order of the threads, or None where nothing was pinned (also where
    the meetings are slow: other processes busy on the CPUs, so that the measure is blurred)."""
    global pinned_cpus
    pinned_cpus = None              # this runtime's pool: not pinned until it is
    if workers < 2 or not enabled():
        return None
    allowed = sorted(os.sched_getaffinity(0))
    if len(allowed) != workers:
        return None
    start = time.perf_counter()
    run_team(PROBE_MEETINGS)
    probe = time.perf_counter() - start
    if probe > PROBE_SLOWEST:
        return None
    meetings = int(min(100, MEASURED_SECONDS / max(probe, 1e-6)) * PROBE_MEETINGS)
    for _ in range(ATTEMPTS):
        before = thread_cpu_seconds()
        start = time.perf_counter()
        run_team(meetings)
        elapsed = time.perf_counter() - start
        threads = busiest_threads(before, thread_cpu_seconds(), elapsed, workers)
        if threads is not None:
            break
    else:
        return None
    try:
        for tid, cpu in zip(threads, allowed):
            os.sched_setaffinity(tid, {cpu})
    except OSError:                 # a thread gone, or no permission: leave them all free
        for tid in threads:
            try:
                os.sched_setaffinity(tid, set(allowed))
            except OSError:
                pass
        return None
    pinned_cpus = allowed
    return allowed
