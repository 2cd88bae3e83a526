"""Walls: an infinite plane and a rotating drum, as small immutable objects.

A wall is a contact partner of infinite mass and radius (docs/model.md, "Walls"):
``R* = R_i``, the contact point ``p = r_i - R_i n`` lies on the wall surface,
and the wall's velocity at ``p`` enters the relative velocity. Each wall has
one or more *surfaces*; a grain keeps one contact history per surface.
"""

import dataclasses

import numpy as np
import taichi as ti

from ._validate import finite_vector, positive, real, unit_vector
from . import field_io
from .fields import FieldGroup
from .material import CONTACT_COEFFICIENTS, Material
from .mesh_wall import MeshWall, cylinder_bounds


def _check_material(material):
    if material is not None and not isinstance(material, Material):
        raise TypeError(f"material must be a taichi_dem.Material or None (the grains' own), "
                        f"got {type(material).__name__}")


def check_wall_material(wall_material, grains):
    """A wall's material lends its contact coefficients only: refuse one whose density or
    radius were set to values of their own, since they would silently do nothing."""
    for name in ("density", "radius"):
        value = getattr(wall_material, name)
        if value not in (getattr(grains, name), getattr(Material, name)):
            raise ValueError(
                f"wall material: {name} = {value!r} does not apply to a wall (a wall's material "
                f"gives only its contact coefficients {', '.join(CONTACT_COEFFICIENTS)}); leave "
                f"{name} at the grains' value {getattr(grains, name)!r}")


def wall_record(wall) -> dict:
    """A JSON-able record of ``wall`` (its type and fields, materials as dicts)."""
    return {"type": type(wall).__name__, **wall.record()}


def wall_from_record(record: dict):
    """The wall a :func:`wall_record` describes."""
    record = dict(record)
    kind = {cls.__name__: cls for cls in WALL_TYPES}[record.pop("type")]
    for key in ("material", "end_wall_material"):
        if record.get(key) is not None:
            record[key] = Material(**record[key])
    return kind(**record)


@dataclasses.dataclass(frozen=True)
class PlaneWall:
    """Infinite plane through ``point`` [m] with unit ``normal`` into the grains; static, or
    turning about ``axis`` through ``center``.

    Distance of a grain centre ``r``: ``h = (r - point) . normal``; overlap
    ``delta = R - h``; contact normal (wall to grain) ``n = normal``.
    ``material``: a :class:`Material` whose contact coefficients the grain-wall
    contacts use (its density and radius do not apply); ``None``: the grains'.

    ``axis`` (a unit vector; ``None``: a static plane, the default) makes the plane
    turn at ``angular_velocity`` [rad/s], right-handed about the axis through ``center``
    (default: ``point``), as a drum does: a tilting table (an axis in the plane), a
    turntable (the axis along the normal). After turning by ``theta`` the plane goes
    through ``center + R(theta) (point - center)`` with normal ``R(theta) normal``, and
    its velocity at a contact point ``p`` is ``Omega axis x (p - center)``; change the
    speed during a run with ``Simulation.set_drum_speed``. A static plane costs no
    turning arithmetic.
    """

    point: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 0.0, 1.0)
    material: Material | None = None
    axis: tuple | None = None
    center: tuple | None = None
    angular_velocity: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "point", finite_vector("point", self.point))
        object.__setattr__(self, "normal", unit_vector("normal", self.normal))
        _check_material(self.material)
        object.__setattr__(self, "angular_velocity", real("angular_velocity", self.angular_velocity))
        if self.axis is None:
            if self.center is not None or self.angular_velocity != 0.0:
                raise ValueError("PlaneWall: center and angular_velocity need an axis to turn about "
                                 "(axis=None is a static plane)")
            return
        object.__setattr__(self, "axis", unit_vector("axis", self.axis))
        object.__setattr__(self, "center", self.point if self.center is None
                           else finite_vector("center", self.center))

    @property
    def turns(self) -> bool:
        """True for a plane with an axis (turning, or able to)."""
        return self.axis is not None

    @property
    def n_surfaces(self) -> int:
        return 1

    @property
    def surface_materials(self) -> tuple:
        """Material of the plane (``None``: the grains')."""
        return (self.material,)

    def record(self) -> dict:
        return dataclasses.asdict(self)

    def bounds(self):
        """None: a plane has no finite extent (a camera frames the grains over it)."""
        return None

    def misplaced(self, position, radius, tolerance):
        """Start-up check: the grains (centres (N, 3), radii (N,)) behind the plane by more
        than ``tolerance`` of their radius, and the word for it."""
        return (position - np.asarray(self.point)) @ np.asarray(self.normal) < -tolerance * radius, "behind"


@dataclasses.dataclass(frozen=True)
class Drum:
    """Inner surface of a cylinder, with optional flat end walls, rotating about its axis.

    Attributes:
        center: middle of the drum on its axis [m].
        axis: direction of the axis (normalised); rotation is right-handed about it.
        radius: inner radius R_d [m].
        length: axial length [m]; the end walls sit at ``center +- length/2 axis``.
        angular_velocity: Omega [rad/s] (change it during a run with
            ``Simulation.set_drum_speed``).
        end_walls: include the two flat end walls (``False``: open ends, e.g.
            with the axis periodic).
        material: a :class:`Material` whose contact coefficients the contacts
            with the shell and the end walls use (its density and radius do not
            apply); ``None``: the grains'.
        end_wall_material: the end walls' own material (e.g. glass end plates on
            a steel shell); ``None``: the same as the shell's.

    Distance of a grain centre ``r``: with ``q = r - center``, axial coordinate
    ``z = q . axis`` and radial part ``q_r = q - z axis`` of length ``rho``,
    the shell overlap is ``delta = rho + R - R_d`` with ``n = -q_r / rho``;
    the end walls' overlaps are ``R - (z + length/2)`` (``n = +axis``) and
    ``R - (length/2 - z)`` (``n = -axis``). The wall velocity at a contact
    point ``p`` is ``Omega axis x (p - center)``, and ``Omega axis`` enters
    ``omega_rel``.
    """

    center: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    radius: float = 0.025
    length: float = 0.01
    angular_velocity: float = 0.0
    end_walls: bool = True
    material: Material | None = None
    end_wall_material: Material | None = None

    def __post_init__(self):
        object.__setattr__(self, "center", finite_vector("center", self.center))
        object.__setattr__(self, "axis", unit_vector("axis", self.axis))
        object.__setattr__(self, "radius", positive("radius", self.radius))
        object.__setattr__(self, "length", positive("length", self.length))
        object.__setattr__(self, "angular_velocity", real("angular_velocity", self.angular_velocity))
        if not isinstance(self.end_walls, bool):
            raise TypeError(f"end_walls must be True or False, got {self.end_walls!r}")
        _check_material(self.material)
        _check_material(self.end_wall_material)

    @property
    def n_surfaces(self) -> int:
        return 3 if self.end_walls else 1

    @property
    def surface_materials(self) -> tuple:
        """Material of the shell and of the end walls (``None``: the grains')."""
        end = self.material if self.end_wall_material is None else self.end_wall_material
        return (self.material, end)

    def record(self) -> dict:
        return dataclasses.asdict(self)

    def bounds(self):
        """(lo, hi) [m]: the box around the drum, turned or not."""
        return cylinder_bounds(self.center, self.axis, self.radius, -self.length / 2, self.length / 2)

    def misplaced(self, position, radius, tolerance):
        """Start-up check: the grains poking out of the shell (or the end walls) by more than
        ``tolerance`` of their radius, and the word for it."""
        rel = position - np.asarray(self.center)
        axial = rel @ np.asarray(self.axis)
        radial = np.linalg.norm(rel - axial[:, None] * np.asarray(self.axis), axis=1)
        out = radial + radius > self.radius + tolerance * radius
        if self.end_walls:
            out |= np.abs(axial) + radius > self.length / 2 + tolerance * radius
        return out, "outside"


WALL_TYPES = (PlaneWall, Drum, MeshWall)


@ti.data_oriented
class WallSet:
    """Fields of the walls of one simulation, and a contact history per grain and surface.

    ``planes`` / ``drums``: struct fields of the wall parameters (in the
    simulation's precision, so f64 runs keep f64 geometry); a plane's point and normal
    are as given, turned each step for a plane with an axis (``turning_planes``). ``xi_t``,
    ``theta_r`` and ``theta_tw``: (N, surfaces) histories, allocated only when
    the effect is on. ``plane_row`` / ``drum_row`` / ``drum_end_row``: each
    wall's row of the simulation's coefficient field (``rows[k]``: the rows of
    wall k's ``surface_materials``; 0 = the grains').
    """

    def __init__(self, group, walls, n_particles, real, effects, rows, plane_motion):
        vec = ti.types.vector(3, real)
        self._dtype = np.float32 if real == ti.f32 else np.float64
        self.walls = tuple(walls)
        self.planes = [w for w in walls if isinstance(w, PlaneWall)]
        self.drums = [w for w in walls if isinstance(w, Drum)]
        self.plane_row = tuple(rows[k][0] for k, w in enumerate(walls) if isinstance(w, PlaneWall))
        self.drum_row = tuple(rows[k][0] for k, w in enumerate(walls) if isinstance(w, Drum))
        self.drum_end_row = tuple(rows[k][1] for k, w in enumerate(walls) if isinstance(w, Drum))
        self.n_planes = len(self.planes)
        self.n_drums = len(self.drums)
        # the turning planes' motion (a Turning of the planes with an axis, made before the
        # group); plane_turn[w]: plane w's index in it, or -1 (static)
        self.turning_planes = plane_motion
        self.plane_turn = tuple(int(np.cumsum([p.turns for p in self.planes])[w] - 1) if p.turns else -1
                                for w, p in enumerate(self.planes))
        # surface slots: planes first, then 3 (or 1) per drum
        self.drum_slot = []
        slot = self.n_planes
        for d in self.drums:
            self.drum_slot.append(slot)
            slot += d.n_surfaces
        self.n_surfaces = slot
        self.drum_end_walls = tuple(d.end_walls for d in self.drums)
        # the wall parameters live in a tree of their own: on Vulkan a host write to a struct
        # field has overwritten the next field of its tree (here: the contact histories)
        self._params = FieldGroup() if self.planes or self.drums else None
        self.plane = self._params.struct({"point": vec, "normal": vec}, (self.n_planes,)) if self.planes else None
        self.drum = self._params.struct({"center": vec, "axis": vec, "radius": real, "half_length": real,
                                         "omega": real}, (self.n_drums,)) if self.drums else None
        if self.planes or self.drums:
            self._params.finalize()
        shape = (n_particles, self.n_surfaces)
        has = self.n_surfaces > 0
        self.xi_t = group.vector(real, shape) if has and effects.tangential else None
        self.theta_r = group.vector(real, shape) if has and effects.rolling_history else None
        self.theta_tw = group.scalar(real, shape) if has and effects.twisting_history else None

    def load(self, origin=(0.0, 0.0, 0.0)):
        """Write the wall parameters into the fields (after the group is finalised),
        positions relative to the simulation's ``origin``. Whole fields are copied from
        numpy."""
        o = np.array(origin, dtype=np.float64)
        dtype = self._dtype
        values = []
        if self.planes:
            values.append((self.plane, {"point": (np.array([w.point for w in self.planes]) - o).astype(dtype),
                                        "normal": np.array([w.normal for w in self.planes], dtype=dtype)}))
        if self.drums:
            values.append((self.drum, {
                "center": (np.array([d.center for d in self.drums]) - o).astype(dtype),
                "axis": np.array([d.axis for d in self.drums], dtype=dtype),
                "radius": np.array([d.radius for d in self.drums], dtype=dtype),
                "half_length": np.array([0.5 * d.length for d in self.drums], dtype=dtype),
                "omega": np.array([d.angular_velocity for d in self.drums], dtype=dtype)}))
        field_io.write(values)

    def set_omega(self, k: int, omega: float):
        """Angular velocity [rad/s] of drum k."""
        (values,) = field_io.read([self.drum])
        values["omega"][k] = omega
        field_io.write([(self.drum, values)])


@ti.func
def plane_overlap(point, normal, r, radius):
    """Overlap [m] of a grain (centre ``r``, ``radius``) with a plane; normal is ``normal``."""
    return radius - (r - point).dot(normal)


@ti.func
def shell_overlap(center, axis, drum_radius, r, radius):
    """Overlap [m] and unit normal (wall to grain, pointing to the axis) with a drum shell."""
    q = r - center
    radial = q - q.dot(axis) * axis
    rho = radial.norm()
    n = axis * 0
    if rho > 0:
        n = -radial / rho
    return rho + radius - drum_radius, n


@ti.func
def rigid_velocity(omega, axis, center, p):
    """Velocity [m/s] at point ``p`` of a body rotating at ``omega`` about ``axis`` through ``center``."""
    return (omega * axis).cross(p - center)
