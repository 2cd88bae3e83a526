"""A sweep's spec: which scene, its fixed options, and the grid or list of points to run.

    scene = "drum"            # a scene name: drum, collision, collapse
    [options]                 # fixed for every point: scene options and Material fields
    duration = 4.0
    periodic = true
    [grid]                    # lists, full factorial (the last key varies fastest)
    rpm = [15, 30, 60]
    mu_r = [0.0, 0.05, 0.1]

Instead of ``[grid]``, ``[[points]]`` tables list the points one by one. Keys are the
scene's option names (``taichi-dem drum --help``, underscores for dashes) or
:class:`taichi_dem.Material` field names (``mu``, ``mu_r``, ``k_r``, ...). Everything is
checked before any point runs: an unknown key, a value of the wrong type, an empty list
or a value the scene refuses raises :class:`SpecError` naming the key.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
import sys
import typing

from ..scenes import accuracy_case
from ..model.material import Material
from ..scenes import collapse, collision, drum
from ..scenes.options import OptionError

if sys.version_info >= (3, 11):
    import tomllib
else:                                   # Python 3.10: the same parser, as a package
    import tomli as tomllib

#: Scenes a sweep can run: (module, options class, what a sweep sets unless the spec says).
#: Sweeps measure: no frames, movie, progress bar or checkpoints unless asked for.
SCENES = {
    "drum": (drum, drum.DrumOptions, dict(frames=False, movie=False, snapshots=False, checkpoint_every=0,
                                          quiet=True)),
    "collision": (collision, collision.CollisionOptions, dict(frames=0)),
    "collapse": (collapse, collapse.CollapseOptions, dict(frames=False, movie=False, snapshots=False,
                                                          checkpoint_every=0, quiet=True)),
    "accuracy": (accuracy_case, accuracy_case.AccuracyOptions, {}),     # taichi-dem study's settings
}
#: Options the sweep itself sets for each point.
SET_BY_SWEEP = ("out", "resume")
MATERIAL_FIELDS = tuple(f.name for f in dataclasses.fields(Material))


class SpecError(ValueError):
    """A spec the sweep refuses; the message names the key."""


@dataclasses.dataclass(frozen=True)
class Point:
    """One simulation of a sweep: its parameters (the spec's keys only) and a stable id."""
    params: dict
    id: str

    def split(self, scene: str) -> tuple[dict, dict]:
        """``(scene options, Material fields)`` of this point."""
        option_names = {f.name for f in dataclasses.fields(SCENES[scene][1])}
        options = {k: v for k, v in self.params.items() if k in option_names}
        return options, {k: v for k, v in self.params.items() if k not in option_names}


@dataclasses.dataclass(frozen=True)
class Spec:
    """A checked spec: ``scene``, fixed ``options``, and ``grid`` (lists) or ``points``."""
    scene: str
    options: dict
    grid: dict
    points_list: tuple = ()
    name: str = "sweep"

    def keys(self) -> list[str]:
        """The parameter names, in the order of the spec: options, then grid or points."""
        keys = list(self.options) + list(self.grid)
        for p in self.points_list:
            keys += [k for k in p if k not in keys]
        return keys

    def points(self) -> list[Point]:
        """Every point: the grid's full factorial (or the listed points) over the options."""
        if self.grid:
            names = list(self.grid)
            rows = [dict(zip(names, values)) for values in itertools.product(*self.grid.values())]
        else:
            rows = [dict(p) for p in self.points_list]
        return [make_point(self.scene, canonical(self.scene, {**self.options, **row})) for row in rows]

    def varied(self) -> list[str]:
        """The keys that take more than one value across the points."""
        points = self.points()
        return [k for k in self.keys() if len({json.dumps(p.params.get(k)) for p in points}) > 1]


def canonical(scene: str, params: dict) -> dict:
    """``params`` with the values of number-typed keys as floats (``rpm = 30`` and ``rpm = 30.0``
    are one simulation, so one point id)."""
    return {k: float(v) if _kind(scene, k) is float else v for k, v in params.items()}


def _kind(scene: str, key: str):
    cls = SCENES[scene][1]
    if key in {f.name for f in dataclasses.fields(cls)}:
        kind = typing.get_type_hints(cls)[key]
        return kind if kind in (bool, int, float, str) else next(a for a in typing.get_args(kind)
                                                                 if a is not type(None))
    return float if key in MATERIAL_FIELDS else None


def make_point(scene: str, params: dict) -> Point:
    """The point of ``params``; its id is a hash of the scene and the parameters, so the
    same spec gives the same ids on every run (how a rerun finds the finished points)."""
    text = json.dumps({"scene": scene, **params}, sort_keys=True)
    return Point(params=params, id=hashlib.sha1(text.encode()).hexdigest()[:12])


def load(source) -> Spec:
    """A checked :class:`Spec` from a TOML file's path, a TOML string's dict, or a Spec."""
    if isinstance(source, Spec):
        return source
    raw, name = read_spec(source, "sweep")
    return check(raw, name)


def read_spec(source, name: str) -> tuple[dict, str]:
    """``(parsed spec, its name)`` of a TOML file's path (named after the file) or a dict."""
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        try:
            with open(path, "rb") as f:
                return tomllib.load(f), os.path.splitext(os.path.basename(path))[0]
        except FileNotFoundError:
            raise SpecError(f"spec file {path!r} not found") from None
        except tomllib.TOMLDecodeError as e:
            raise SpecError(f"{path}: not valid TOML: {e}") from None
    if not isinstance(source, dict):
        raise TypeError(f"spec must be a path or a dict, got {type(source).__name__}")
    return dict(source), name


def check(raw: dict, name: str = "sweep", extra_tables: tuple = ()) -> Spec:
    """Check a parsed spec against the scene's options and Material's fields.
    ``extra_tables``: further top-level tables a caller (calibration) reads itself."""
    unknown = set(raw) - {"scene", "options", "grid", "points", *extra_tables}
    if unknown:
        raise SpecError(f"unknown top-level key(s) {sorted(unknown)}: a spec has scene, [options], "
                        f"[grid] or [[points]]")
    scene = raw.get("scene")
    if scene not in SCENES:
        raise SpecError(f"scene must be one of {sorted(SCENES)}, got {scene!r}")
    options = _table(raw, "options")
    grid = _table(raw, "grid")
    points = raw.get("points", [])
    if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
        raise SpecError("points must be an array of tables ([[points]])")
    if grid and points:
        raise SpecError("give either [grid] or [[points]], not both")
    if not grid and not points and not extra_tables:
        raise SpecError("nothing to sweep: give a [grid] of lists or [[points]]")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SpecError(f"grid.{key} must be a non-empty list of values, got {values!r}")
        if key in options:
            raise SpecError(f"{key} is in both [options] and [grid]")
    for key, value in options.items():
        check_value(scene, f"options.{key}", key, value)
    for key, values in grid.items():
        for k, value in enumerate(values):
            check_value(scene, f"grid.{key}[{k}]", key, value)
    for k, p in enumerate(points):
        for key, value in p.items():
            if key in options:
                raise SpecError(f"points[{k}].{key} is also in [options]")
            check_value(scene, f"points[{k}].{key}", key, value)
    spec = Spec(scene=scene, options=options, grid=grid, points_list=tuple(points), name=name)
    seen = {}
    for k, point in enumerate(spec.points()):
        if point.id in seen:
            raise SpecError(f"points {seen[point.id]} and {k} are the same simulation: {point.params}")
        seen[point.id] = k
        build_options(scene, point)              # what the scene itself refuses, before any run
    return spec


def _table(raw: dict, name: str) -> dict:
    value = raw.get(name, {})
    if not isinstance(value, dict):
        raise SpecError(f"{name} must be a table ([{name}]), got {value!r}")
    return dict(value)


def check_value(scene: str, where: str, key: str, value) -> None:
    """Refuse an unknown key or a value of the wrong type; ``where`` names it in the spec."""
    cls = SCENES[scene][1]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if key in SET_BY_SWEEP:
        raise SpecError(f"{where}: {key!r} is set by the sweep for each point (use --out for the folder)")
    if key in fields:
        kind = _kind(scene, key)                                                     # Optional[X]: X
        choices = fields[key].metadata.get("choices")
    elif key in MATERIAL_FIELDS:
        if key == "radius" and "grain_radius" in fields:
            raise SpecError(f"{where}: the {scene} scene sets the grains' radius with grain_radius")
        kind, choices = float, None
    else:
        raise SpecError(f"{where}: unknown key {key!r}: the {scene} scene's options are "
                        f"{sorted(set(fields) - set(SET_BY_SWEEP))}; Material's fields are {list(MATERIAL_FIELDS)}")
    if not _is(value, kind):
        raise SpecError(f"{where} must be {_NAMES[kind]}, got {value!r}")
    if choices and value not in choices:
        raise SpecError(f"{where} must be one of {[c for c in choices if c is not None]}, got {value!r}")


_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def _is(value, kind) -> bool:
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, kind)


def build_options(scene: str, point: Point, out: str = "."):
    """``(scene options, Material)`` of a point, with the sweep's defaults; what the scene
    or Material refuses is a :class:`SpecError` naming the key."""
    _, cls, defaults = SCENES[scene]
    options, material = point.split(scene)
    try:
        o = cls(**{**defaults, **options, "out": out})
    except OptionError as e:
        raise SpecError(f"{e.name}: {e.message} (point {point.params})") from None
    try:
        mat = Material(**material)
    except (ValueError, TypeError) as e:
        raise SpecError(f"Material: {e} (point {point.params})") from None
    return o, mat
