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

from .backend import ensure_initialized, init
from .material import NORMAL_MODELS, ROLLING_MODELS, Effects, Material
from .simulation import NonFiniteStateError, Simulation
from .timestep import contact_time, critical_dt, dt_fraction, restitution
from .mesh_wall import MeshWall
from .walls import Drum, PlaneWall
from .recorder import Recorder
from .runner import SceneRunner, Stage, run_scene

__all__ = [
    "Drum", "Effects", "Material", "MeshWall", "NORMAL_MODELS", "NonFiniteStateError", "PlaneWall",
    "ROLLING_MODELS", "Recorder", "SceneRunner", "Simulation", "Stage", "contact_time", "critical_dt",
    "dt_fraction", "ensure_initialized", "init", "restitution", "run_scene",
]
