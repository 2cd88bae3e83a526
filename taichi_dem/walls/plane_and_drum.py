"""Walls: an infinite plane and a rotating drum, as small immutable objects.

A wall is a contact partner of infinite mass and radius (docs/model.md, "Walls"):
``R* = R_i``, the contact point ``p = r_i - R_i n`` lies on the wall surface,
and the wall's velocity at ``p`` enters the relative velocity. Each wall has
one or more *surfaces*; a grain keeps one contact history per surface.
"""

import dataclasses

import numpy as np
import taichi as ti

from ..core.arguments import finite_vector, positive, real, unit_vector
from ..model.material import CONTACT_COEFFICIENTS, Material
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


def drum_frame(axis, gravity):
    """Unit vectors (along the axis, up, horizontal) of a drum's cross-section."""
    axis = np.asarray(axis, float)
    g = np.asarray(gravity if gravity is not None else (0.0, 0.0, -1.0), float)
    up = -g - (-g @ axis) * axis
    if np.linalg.norm(up) < 1e-12:
        raise ValueError("gravity is parallel to the drum axis: the drum has no 'bottom'")
    up /= np.linalg.norm(up)
    return axis, up, np.cross(axis, up)


WALL_TYPES = (PlaneWall, Drum, MeshWall)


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
