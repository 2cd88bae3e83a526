"""Module paths from before the package was arranged into wings, still importable.

``import taichi_dem.timestep``, ``from taichi_dem.mesh_shapes import drum_with_lifters`` and
``td.timestep.critical_dt`` keep working: each old path is the module now at its new path
(the same module object, so state and ``monkeypatch`` act on the real one), with a
``DeprecationWarning`` that names the new path. ``taichi_dem.walls`` is now a folder; its
``__init__`` gives the old module's names.
"""
import importlib
import importlib.abc
import importlib.util
import sys
import types
import warnings

PACKAGE = "taichi_dem"

#: old module (under taichi_dem) -> its module now
MOVED_MODULES = {
    "_validate": "core.arguments", "backend": "core.backend", "cpus": "core.cpus",
    "fields": "core.field_groups", "field_io": "core.host_copies", "state": "core.particles",
    "periodic": "core.periodic_box", "workers": "core.workers",
    "material": "model.material", "coefficients": "model.coefficients", "timestep": "model.timestep",
    "wall_motion": "walls.rotation_fields", "drum_motion": "walls.rotation_speeds",
    "mesh_wall": "walls.mesh_wall", "mesh_files": "walls.mesh_files", "mesh_shapes": "walls.mesh_shapes",
    "mesh_topology": "walls.mesh_topology", "mesh_geometry": "walls.mesh_fields",
    "reorder": "contacts.grain_order",
    "forces.pairs": "forces.pair_loads", "forces.walls": "forces.wall_loads", "forces.mesh_walls": "forces.mesh_loads",
    "simulation": "engine.simulation", "assembly": "engine.build", "stepping": "engine.step_kernels",
    "stepper": "engine.host_stepper", "integrate": "engine.integrator", "resume": "engine.state_dict",
    "startup_checks": "engine.startup_checks",
    "runner": "run.scene_runner", "recorder": "run.recorder", "drum_recorder": "run.drum_recorder",
    "fill": "scenes.fill", "bench.accuracy_cases": "scenes.accuracy_case",
    "export.lammps_deck": "export.granular_model",
}

def _warn(old: str, new: str):
    warnings.warn(f"{PACKAGE}.{old} is now {PACKAGE}.{new}; the old path will go in a later version",
                  DeprecationWarning, stacklevel=3)


def module(old: str):
    """The module now at the place of the old module ``old`` (warning once per use)."""
    new = MOVED_MODULES[old]
    _warn(old, new)
    return importlib.import_module(f"{PACKAGE}.{new}")


class _OldPathFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """``import taichi_dem.<old>``: the new module itself under the old name."""

    def find_spec(self, fullname, path=None, target=None):
        old = fullname[len(PACKAGE) + 1:] if fullname.startswith(PACKAGE + ".") else None
        if old not in MOVED_MODULES:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        return None

    def exec_module(self, alias: types.ModuleType):
        # the import system returns what sys.modules holds after this: the real module, so the
        # placeholder ``alias`` is dropped and later imports get the real module at once
        sys.modules[alias.__name__] = module(alias.__name__[len(PACKAGE) + 1:])


def install():
    """Let the old paths import (once per process)."""
    if not any(isinstance(f, _OldPathFinder) for f in sys.meta_path):
        sys.meta_path.append(_OldPathFinder())
