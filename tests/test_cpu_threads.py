"""The CPU threads: as many as the CPUs this process may use (affinity mask, cgroup CPU quota),
and a workers' barrier that still meets quickly when two workers share one CPU."""
import json
import os
import subprocess
import sys

import pytest

from helpers import two_cpus
from taichi_dem.core import backend, cpus, workers
from taichi_dem.core.cpus import usable_cpus

V2 = "/sys/fs/cgroup/cpu.max"
V1_QUOTA, V1_PERIOD = "/sys/fs/cgroup/cpu/cpu.cfs_quota_us", "/sys/fs/cgroup/cpu/cpu.cfs_period_us"


def count(affinity, files, cpu_count=8):
    return usable_cpus(affinity=affinity, cgroup_files=files, cpu_count=cpu_count)


def test_no_quota_is_the_affinity_mask():
    for files in ({}, {V2: "max 100000\n"}, {V2: "max\n"}, {V1_QUOTA: "-1\n", V1_PERIOD: "100000\n"}):
        got = count(2, files)
        assert got.count == 2, files
        assert "affinity mask: 2 CPUs of 8" in got.source and "no cgroup quota" in got.source


def test_a_v2_quota_rounds_up_and_binds_when_below_the_mask():
    assert count(4, {V2: "150000 100000\n"}).count == 2                 # 1.5 CPUs -> 2 threads
    assert count(4, {V2: "200000 100000\n"}).count == 2
    assert count(4, {V2: "50000 100000\n"}).count == 1                  # half a CPU -> 1
    got = count(4, {V2: "100000 100000\n"})
    assert got.count == 1 and got.source.startswith("a cgroup quota of 1 CPU (") and V2 in got.source


def test_the_mask_binds_when_below_the_quota():
    got = count(1, {V2: "400000 100000\n"})
    assert got.count == 1 and got.source.startswith("the affinity mask: 1 CPU of 8")
    assert "a cgroup quota of 4 CPUs" in got.source


def test_a_v1_quota():
    assert count(4, {V1_QUOTA: "150000\n", V1_PERIOD: "100000\n"}).count == 2
    assert count(4, {V1_QUOTA: "300000\n", V1_PERIOD: "100000\n"}).count == 3
    assert count(2, {V1_QUOTA: "300000\n", V1_PERIOD: "100000\n"}).count == 2
    # the cpu controller mounted with cpuacct, this process in a nested cgroup of it
    files = {"/proc/self/cgroup": "12:memory:/job\n4:cpu,cpuacct:/slurm/job7\n0::/\n",
             "/sys/fs/cgroup/cpu,cpuacct/slurm/job7/cpu.cfs_quota_us": "200000",
             "/sys/fs/cgroup/cpu,cpuacct/slurm/job7/cpu.cfs_period_us": "100000"}
    assert count(16, files).count == 2


def test_the_tightest_quota_of_the_cgroup_and_its_ancestors():
    files = {"/proc/self/cgroup": "0::/kubepods/pod1/c1\n",
             "/sys/fs/cgroup/kubepods/pod1/c1/cpu.max": "max 100000",
             "/sys/fs/cgroup/kubepods/pod1/cpu.max": "250000 100000",
             "/sys/fs/cgroup/kubepods/cpu.max": "800000 100000"}
    got = count(8, files)
    assert got.count == 3 and "/sys/fs/cgroup/kubepods/pod1/cpu.max" in got.source
    # v1 and v2 both present (a hybrid host): the tighter one
    assert count(8, {V2: "300000 100000", V1_QUOTA: "100000", V1_PERIOD: "100000"}).count == 1


def test_unreadable_or_malformed_files_are_no_quota():
    for files in ({V2: ""}, {V2: "lots 100000"}, {V2: "100000 0"}, {V1_QUOTA: "150000"},
                  {V1_QUOTA: "x", V1_PERIOD: "100000"}, {V1_QUOTA: "0", V1_PERIOD: "100000"}):
        assert count(2, files).count == 2, files


def test_without_an_affinity_mask_os_cpu_count():
    got = count(None, {}, cpu_count=6)
    assert got.count == 6 and got.source.startswith("os.cpu_count(): 6 CPUs")
    assert count(None, {}, cpu_count=None).count == 1
    assert count(None, {V2: "150000 100000"}, cpu_count=6).count == 2


def test_this_machine():
    files = cpus.read_cgroup_files()
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in files.items())
    got = usable_cpus()
    assert 1 <= got.count <= (os.cpu_count() or 1)
    assert backend.cpu_threads() >= 1


def _run(script, tmp_path, **env):
    environ = {k: v for k, v in os.environ.items() if k != "TAICHI_DEM_THREADS"}
    environ.update(env)
    environ.setdefault("TI_OFFLINE_CACHE_FILE_PATH", str(tmp_path / "ticache"))
    path = tmp_path / "script.py"               # a file: Taichi reads its kernels' source
    path.write_text(script)
    out = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=300,
                         env=environ)
    assert out.returncode == 0, out.stdout + out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


PINNED_INIT = """
import json, os
os.sched_setaffinity(0, {%d})
from taichi_dem import backend
backend.init()
print(json.dumps(dict(threads=backend.cpu_threads(), source=backend.threads_source(),
                      serial_below=backend.serial_below())))
"""


def test_one_cpu_in_the_affinity_mask_gives_one_thread(tmp_path):
    cpus = two_cpus()
    got = _run(PINNED_INIT % cpus[0], tmp_path)
    assert got["threads"] == 1 and "affinity mask: 1 CPU" in got["source"]
    assert got["serial_below"] == backend.SERIAL_BELOW_FEW_THREADS
    got = _run(PINNED_INIT % cpus[0], tmp_path, TAICHI_DEM_THREADS="2")     # asked for: as asked
    assert got["threads"] == 2 and got["source"] == "TAICHI_DEM_THREADS=2"


ROUNDS = 1000
PINNED_MEETINGS = """
import json, os, time
os.sched_setaffinity(0, {%d})
import taichi as ti
from taichi_dem import backend, cpus, workers
from taichi_dem.core.field_groups import FieldGroup
backend.init(threads=2)

group = FieldGroup()
team = workers.WorkerTeam(group, 2)
probe = ti.field(ti.i32, ())
group.finalize()
team.reset()

@ti.kernel
def spin_alone(n: ti.i32, zero: ti.i32) -> ti.i32:     # the barrier's spins, one thread, nobody to wait for
    ti.loop_config(serialize=True)
    for i in range(n):
        ti.atomic_add(probe[None], zero)
    return probe[None]

spin_alone(10, 0)
t0 = time.perf_counter()
spin_alone(workers.YIELD_AFTER, 0)
spin = time.perf_counter() - t0
workers._meet(team, 5)                                   # compiled (or loaded from the cache)
t0 = time.perf_counter()
failed = workers._meet(team, %d)
print(json.dumps(dict(seconds=time.perf_counter() - t0, failed=failed, spin=spin, yields=team.yields())))
"""


def test_two_workers_on_one_cpu_still_meet(tmp_path):
    """Two workers on one CPU: a barrier that only spins waits for the scheduler's next switch at
    every meeting (5 ms each on the 2-CPU VM this was written on: 1000 meetings, 5 s); one that
    gives the CPU away after ``YIELD_AFTER`` spins needs those spins and a switch (0.07 s). The
    bound: per meeting 8 x the time of YIELD_AFTER spins alone + 1 ms for the switches, + 2 s.
    The second run loads the kernel from Taichi's offline cache (its call address is fixed)."""
    cpus = two_cpus()
    for run in ("compiled", "cached"):
        got = _run(PINNED_MEETINGS % (cpus[0], ROUNDS), tmp_path)
        if not got["yields"]:
            pytest.skip("the barrier cannot yield here (not Linux x86-64): it spins only")
        assert got["failed"] == 0, run
        bound = ROUNDS * (8 * got["spin"] + 1e-3) + 2.0
        assert got["seconds"] < bound, (run, got)


def test_spin_only_teams_compile_no_yield():
    from taichi_dem.core.field_groups import FieldGroup
    group = FieldGroup()
    spin_only = workers.WorkerTeam(group, 2, yield_after=None)
    default = workers.WorkerTeam(group, 2)
    group.finalize()
    assert not spin_only.yields()
    assert default.yields() == (workers.yield_available())
    for team in (spin_only, default):
        team.reset()
        if backend.on_cpu() and backend.cpu_threads() >= 2:
            assert workers._meet(team, 50) == 0
    group.destroy()
