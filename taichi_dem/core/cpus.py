"""The CPUs this process may use: its affinity mask, capped by a cgroup CPU quota.

``os.cpu_count()`` is the machine's; a process may be allowed fewer: an affinity
mask (taskset, a SLURM job's cpuset, a container's ``--cpuset-cpus``) or a cgroup
CPU quota (a container's ``--cpus``, a Kubernetes CPU limit). Threads past those
share a CPU: the workers' barriers then wait for the scheduler to switch them (the
928-grain drum on 2 threads pinned to one CPU: 0.01 x the speed of one thread with a
barrier that only spins, 0.5 x with :mod:`taichi_dem.core.workers`' yielding one).
:func:`usable_cpus` is a pure function of what it is given (the files' contents),
so it is tested on hand-made inputs.
"""
from __future__ import annotations

import os
import sys
import typing

CGROUP_ROOT = "/sys/fs/cgroup"                  # cgroup v2 (unified), or v1's mount points under it
CGROUP_V1_CPU = ("cpu", "cpu,cpuacct", "cpuacct,cpu")   # v1 mount points of the cpu controller


class CpuCount(typing.NamedTuple):
    """CPUs a process may use, and where that count came from (for ``taichi-dem info``)."""
    count: int
    source: str


def _cgroup_dirs(proc_self_cgroup: str | None) -> list[tuple[str, str]]:
    """``(version, directory)`` of the cgroups whose CPU quota binds this process, innermost first:
    its own cgroup and each ancestor (a parent's quota binds its children), from the lines of
    /proc/self/cgroup, and always the mount roots (a container's own cgroup, without cgroupns)."""
    found = []
    for line in (proc_self_cgroup or "").splitlines():
        parts = line.strip().split(":", 2)
        if len(parts) != 3 or not parts[2].startswith("/"):
            continue
        hid, controllers, path = parts
        if hid == "0" and controllers == "":
            mounts = [("v2", CGROUP_ROOT)]
        elif "cpu" in controllers.split(","):
            mounts = [("v1", f"{CGROUP_ROOT}/{m}") for m in CGROUP_V1_CPU]
        else:
            continue
        for version, mount in mounts:
            level = path.rstrip("/")
            while level:
                found.append((version, mount + level))
                level = level.rsplit("/", 1)[0]
    roots = [("v2", CGROUP_ROOT)] + [("v1", f"{CGROUP_ROOT}/{m}") for m in CGROUP_V1_CPU]
    return found + [r for r in roots if r not in found]


def _quota(version: str, directory: str, files) -> tuple[float, int, str] | None:
    """The CPU quota set in one cgroup directory: ``(CPUs, whole CPUs rounded up, what set it)``."""
    if version == "v2":
        name = f"{directory}/cpu.max"
        text = files.get(name)
        if text is None:
            return None
        fields = text.split()
        if len(fields) < 1 or fields[0] == "max":
            return None
        try:
            quota, period = int(fields[0]), int(fields[1]) if len(fields) > 1 else 100000
        except ValueError:
            return None
        detail = f"{name}: {' '.join(fields[:2])}"
    else:
        qname, pname = f"{directory}/cpu.cfs_quota_us", f"{directory}/cpu.cfs_period_us"
        if files.get(qname) is None or files.get(pname) is None:
            return None
        try:
            quota, period = int(files[qname].strip()), int(files[pname].strip())
        except ValueError:
            return None
        detail = f"{qname}: {quota}, cpu.cfs_period_us: {period}"
    if quota <= 0 or period <= 0:                 # -1 (v1): no quota
        return None
    return quota / period, max(1, -(-quota // period)), detail


def cgroup_quota(cgroup_files) -> tuple[float, int, str] | None:
    """The tightest CPU quota in ``cgroup_files`` (``{path: contents}``: /proc/self/cgroup and the
    cgroup files of :func:`read_cgroup_files`) as ``(CPUs, whole CPUs rounded up, what set it)``,
    or None where none is set."""
    quotas = [q for version, d in _cgroup_dirs(cgroup_files.get("/proc/self/cgroup"))
              if (q := _quota(version, d, cgroup_files)) is not None]
    return min(quotas, default=None)


def read_cgroup_files() -> dict[str, str]:
    """/proc/self/cgroup and the cgroup CPU quota files that exist and can be read."""
    def read(path):
        try:
            with open(path) as f:
                return f.read()
        except (OSError, UnicodeDecodeError):
            return None
    files = {}
    own = read("/proc/self/cgroup")
    if own is not None:
        files["/proc/self/cgroup"] = own
    for version, d in _cgroup_dirs(own):
        names = ("cpu.max",) if version == "v2" else ("cpu.cfs_quota_us", "cpu.cfs_period_us")
        for name in names:
            text = read(f"{d}/{name}")
            if text is not None:
                files[f"{d}/{name}"] = text
    return files


_READ = object()


def usable_cpus(affinity=_READ, cgroup_files=_READ, cpu_count=_READ) -> CpuCount:
    """The CPUs this process may use: the affinity mask's, or ``os.cpu_count()`` where there is
    none (not Linux), no more than a cgroup CPU quota allows (rounded up: 1.5 CPUs -> 2).

    Each argument left out is read from the system: ``affinity`` (CPUs in the mask, None: no
    mask), ``cgroup_files`` (``{path: contents}``, as :func:`read_cgroup_files` returns them),
    ``cpu_count``. Given, they make this a pure function of its inputs."""
    if affinity is _READ:
        try:
            affinity = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            affinity = None
    if cpu_count is _READ:
        cpu_count = os.cpu_count()
    if cgroup_files is _READ:
        cgroup_files = read_cgroup_files() if sys.platform.startswith("linux") else {}
    if affinity:
        count, source = affinity, f"the affinity mask: {_cpus(affinity)}"
        if cpu_count and cpu_count != affinity:
            source += f" of {cpu_count}"
    else:
        count, source = max(1, cpu_count or 1), f"os.cpu_count(): {_cpus(cpu_count or 1)}"
    quota = cgroup_quota(cgroup_files)
    if quota is None:
        return CpuCount(count, source + "; no cgroup quota")
    cpus, limit, detail = quota
    if limit < count:
        return CpuCount(limit, f"a cgroup quota of {_cpus(cpus)} ({detail}); {source}")
    return CpuCount(count, f"{source}; a cgroup quota of {_cpus(cpus)} ({detail})")


def _cpus(n: float) -> str:
    return f"{n:g} CPU" + ("s" if n != 1 else "")
