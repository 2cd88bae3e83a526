"""CPU workers pinned one to a CPU where a team fills the affinity mask (core/pinning.py), the
main thread left free; nothing pinned where asked not to, or with more workers than CPUs."""
import json
import os
import subprocess
import sys

import pytest

from helpers import two_cpus
from taichi_dem.core import pinning


def test_the_busiest_threads_other_than_the_main_one():
    main = os.getpid()
    before = {main: 0.0, 11: 1.0, 12: 2.0, 13: 0.0}
    after = {main: 9.0, 11: 1.9, 12: 2.95, 13: 0.1, 14: 0.2}        # 14: started since
    assert pinning.busiest_threads(before, after, 1.0, 2) == [12, 11]
    # fewer threads that ran for a fifth of the launch than asked for: nothing is named
    assert pinning.busiest_threads(before, after, 1.0, 3) is None
    assert pinning.busiest_threads(before, {main: 5.0, 11: 2.0}, 1.0, 2) is None
    # a third thread nearly as busy as the two: they are not told apart
    assert pinning.busiest_threads(before, {**after, 14: 0.5}, 1.0, 2) is None
    # other processes took part of the CPUs: the two ran a third of the launch each
    assert pinning.busiest_threads(before, {main: 0.1, 11: 1.3, 12: 2.35, 13: 0.02}, 1.0, 2) == [12, 11]


def _two_cpus():
    if not sys.platform.startswith("linux"):
        pytest.skip("threads are pinned on Linux only")
    return two_cpus()[:2]


TEAM = """
import json, os
os.sched_setaffinity(0, set(%r))
from taichi_dem import backend
from taichi_dem.core import pinning, workers
pinning.PROBE_SLOWEST = 5.0     # the other test processes may keep the CPUs busy: pin all the same
backend.init()
team = workers.team_size(backend.cpu_threads())
masks = {}
for name in os.listdir("/proc/self/task"):
    with open(f"/proc/self/task/{name}/status") as f:
        line = [x for x in f if x.startswith("Cpus_allowed_list:")][0]
    masks[name] = line.split(":", 1)[1].strip()
print(json.dumps(dict(team=team, threads=backend.cpu_threads(), main=masks.pop(str(os.getpid())),
                      others=sorted(masks.values()), pinned=pinning.pinned_cpus)))
"""


def _run(tmp_path, cpus, **env):
    environ = {k: v for k, v in os.environ.items() if k not in ("TAICHI_DEM_THREADS", "TAICHI_DEM_PIN_THREADS")}
    environ.update(env)
    environ.setdefault("TI_OFFLINE_CACHE_FILE_PATH", str(tmp_path / "ticache"))
    path = tmp_path / "team.py"
    path.write_text(TEAM % (cpus,))
    out = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=300, env=environ)
    assert out.returncode == 0, out.stdout + out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _single(masks):
    return [m for m in masks if m.isdigit()]


def test_a_team_that_fills_the_mask_has_one_thread_on_each_cpu(tmp_path):
    cpus = _two_cpus()
    got = _run(tmp_path, cpus)
    assert got["team"] == got["threads"] == 2
    assert got["pinned"] == cpus
    assert sorted(int(m) for m in _single(got["others"])) == cpus       # one thread on each CPU
    assert not got["main"].isdigit()                                    # the main thread: the mask


def test_nothing_pinned_when_asked_not_to_or_with_more_workers_than_cpus(tmp_path):
    cpus = _two_cpus()
    got = _run(tmp_path, cpus, TAICHI_DEM_PIN_THREADS="0")
    assert got["team"] == 2 and got["pinned"] is None and _single(got["others"]) == []
    got = _run(tmp_path, cpus, TAICHI_DEM_THREADS="3")     # (a team of 3, or of 1 where they did not meet)
    assert got["threads"] == 3 and got["pinned"] is None and _single(got["others"]) == []
    got = _run(tmp_path, cpus[:1], TAICHI_DEM_THREADS="2")              # two workers, one CPU
    assert got["team"] == 2 and got["pinned"] is None
