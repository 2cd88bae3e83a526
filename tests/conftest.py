"""Test set-up: Taichi on the CPU, once per session, with kernel bounds checks off.

``TAICHI_DEM_ARCH=gpu pytest`` runs the same tests on a GPU.
"""
import pytest

import taichi_dem as td
from taichi_dem import backend


def pytest_configure(config):
    if not backend.is_initialized():
        td.init()


@pytest.fixture(autouse=True)
def _free_simulations():
    """Each test's simulations are destroyed after it: Taichi's CPU runtime holds at most 512
    field trees at once, and a session of this size would pass that (silently corrupting
    the runtime) if simulations were kept."""
    yield
    from taichi_dem.simulation import destroy_all
    destroy_all()
