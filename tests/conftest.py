"""Test set-up: Taichi on the CPU, once per session, with kernel bounds checks off.

``TAICHI_DEM_ARCH=gpu pytest`` runs the same tests on a GPU.
"""
import pytest

import taichi_dem as td
from taichi_dem import backend


def pytest_configure(config):
    if not backend.is_initialized():
        td.init()
