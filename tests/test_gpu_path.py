"""The GPU code path (parallel loops, no CPU-only features), run here on Vulkan: Mesa's
lavapipe executes Taichi's SPIR-V on the CPU, in f64. The same drum on Vulkan and on the
CPU must follow the same trajectory to the bit: forces are gathered per grain in a fixed
order, so thread scheduling cannot change a sum."""
import os
import subprocess
import sys

import numpy as np
import pytest

from taichi_dem.core.backend import gpu_runtime_present

HERE = os.path.dirname(os.path.abspath(__file__))
LAVAPIPE = any(f.startswith("lvp_icd") for f in os.listdir("/usr/share/vulkan/icd.d")) \
    if os.path.isdir("/usr/share/vulkan/icd.d") else False

pytestmark = pytest.mark.skipif(not (gpu_runtime_present() and LAVAPIPE),
                                reason="no Vulkan here (apt-get install mesa-vulkan-drivers)")


def run_on(arch, tmp_path, scene="drum"):
    out = tmp_path / f"{arch}_{scene}.npz"
    proc = subprocess.run([sys.executable, os.path.join(HERE, "gpu_path_run.py"), arch, str(out), scene],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(out)


def test_a_drum_on_vulkan_follows_the_cpu_trajectory_to_the_bit(tmp_path):
    cpu, vk = run_on("cpu", tmp_path), run_on("vulkan", tmp_path)
    assert str(vk["arch"]) == "vulkan" and str(cpu["arch"]) == "x64"
    # the drum turned and the grains are in contact: the run exercised the contact pool and walls
    assert int(cpu["touching"]) > 100 and int(cpu["rebuilds"]) > 1
    assert np.abs(cpu["velocity"]).max() > 1e-3
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(vk[key], cpu[key], err_msg=key)


def test_a_pool_that_grows_during_the_run_on_vulkan_follows_the_cpu_to_the_bit(tmp_path):
    """On a GPU the lists are rebuilt on the device; lists that no longer fit stop the queue,
    and the host grows the pool from the lists saved before that rebuild: no contact and no
    history may be lost on the way (a second rebuild in the same queue once lost them)."""
    cpu, vk = run_on("cpu", tmp_path, "pile"), run_on("vulkan", tmp_path, "pile")
    assert list(cpu["capacity"]) == list(vk["capacity"])
    assert cpu["capacity"][0] == 1 and len(set(cpu["capacity"][1:])) >= 2   # it grew during the run
    assert int(vk["rebuilds"]) == int(cpu["rebuilds"])
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(vk[key], cpu[key], err_msg=key)


def test_a_mesh_drum_on_vulkan_follows_the_cpu_to_the_bit(tmp_path):
    """The mesh-wall path on a GPU: grain-mesh lists rebuilt on the device inside the queue,
    the mesh's angle counted on the device between read-backs."""
    cpu, vk = run_on("cpu", tmp_path, "mesh"), run_on("vulkan", tmp_path, "mesh")
    assert int(cpu["touching"]) > 30 and int(cpu["rebuilds"]) > 1
    assert np.abs(cpu["velocity"]).max() > 1e-3
    assert int(vk["rebuilds"]) == int(cpu["rebuilds"])
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(vk[key], cpu[key], err_msg=key)
