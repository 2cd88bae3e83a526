"""taichi_dem: discrete element simulation of spherical grains on Taichi.

The public API::

    import taichi_dem as td
    sim = td.Simulation(td.Material(), td.Effects(rolling="sds"), dt=1e-6)
    sim.add_wall(td.Drum(radius=0.025, length=0.01, angular_velocity=3.14))
    sim.add_particles(positions)
    sim.step(100)
    snap = sim.snapshot()
    td.run_scene(sim, "renders/my_scene", duration=0.5, settle=0.2)   # frames, CSV, movie, resume
"""
import os

# Taichi prints a version banner on import; `taichi-dem info` reports the version instead
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")

from .core.backend import ensure_initialized, init
from .model.material import NORMAL_MODELS, ROLLING_MODELS, Effects, Material
from .engine.simulation import NonFiniteStateError, Simulation
from .model.timestep import contact_time, critical_dt, dt_fraction, restitution
from .walls.mesh_wall import MeshWall
from .walls.plane_and_drum import Drum, PlaneWall
from .run.recorder import Recorder
from .run.scene_runner import SceneRunner, Stage, run_scene

from .core import old_paths as _old_paths

_old_paths.install()


def __getattr__(name):
    """``td.timestep`` and the other modules from before the wings: the module at its new path."""
    if name in _old_paths.MOVED_MODULES:
        return _old_paths.module(name)
    raise AttributeError(f"module 'taichi_dem' has no attribute {name!r}")


__all__ = [
    "Drum", "Effects", "Material", "MeshWall", "NORMAL_MODELS", "NonFiniteStateError", "PlaneWall",
    "ROLLING_MODELS", "Recorder", "SceneRunner", "Simulation", "Stage", "contact_time", "critical_dt",
    "dt_fraction", "ensure_initialized", "init", "restitution", "run_scene",
]
