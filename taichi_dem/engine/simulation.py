"""Simulation: built once from (material, effects, walls, grains), then stepped.

Data flows one way: parameters -> particles -> contacts -> forces ->
integrate. Everything the scene does not ask for (tangential friction, a
rolling model, gravity, walls, periodic axes) is a compile-time ``ti.static``
branch that is never compiled and whose fields are never allocated.
"""

import weakref

import numpy as np
import taichi as ti

from . import build, state_dict, host_stepper, step_kernels
from ..core import backend, host_copies
from ..model import timestep
from ..core.arguments import choice, count, finite_vector, points, radii, real
from .build import PRECISIONS
from ..contacts.neighbours import count_touching
from ..io import checkpoint
from ..walls.rotation_speeds import DrumMotion
from ..model.material import Effects, Material
from ..walls.mesh_wall import MeshWall
from ..core.periodic_box import parse_periodic
from .host_stepper import NonFiniteStateError
from ..walls.plane_and_drum import WALL_TYPES, Drum, PlaneWall, check_wall_material
from ..core.workers import team_size

__all__ = ["NonFiniteStateError", "Simulation", "destroy_all"]
_LIVE = weakref.WeakSet()     # every Simulation made in this process (for destroy_all)


def destroy_all():
    """Destroy every simulation of this process (see :meth:`Simulation.destroy`)."""
    for sim in list(_LIVE):
        sim.destroy()


@ti.data_oriented
class Simulation:
    """A DEM simulation of spherical grains with the Voigt contact model.

    Args:
        material: :class:`Material` (default: Table 1).
        effects: :class:`Effects` (default: everything on, gravity -z).
        dt: time step [s] (default ``t_c / 50`` of two default grains); must be
            below the stability bound (:func:`taichi_dem.model.timestep.critical_dt`).
        precision: ``"f32"`` or ``"f64"``.
        periodic: periodic axes, e.g. ``{"x": (0.0, 0.022)}``, or ``None``.
        skin: Verlet skin [m] (default 0.2 x the smallest radius): the lists
            hold pairs within ``R_i + R_j + skin`` and are rebuilt when a grain
            has moved ``skin / 2``. ``0`` rebuilds every step.
        contacts_per_grain: initial capacity of each grain's half list of
            partners (j > i), and of the pool: that many pairs per grain on
            average (both grow on demand). Default: lists of up to
            :data:`~taichi_dem.contacts.pool.ROWS_TO_START` partners and
            :data:`~taichi_dem.contacts.pool.PAIRS_PER_GRAIN_TO_START` pairs per
            grain, room for a dense packing of equal grains.
        origin: point [m] the fields store positions relative to (default: the
            centroid of the grains at the first step). Snapshots and walls use
            world coordinates; the offset keeps f32 precise far from (0, 0, 0).
        sort_every: steps between renewals of the grains' order in memory
            (cell order, :mod:`taichi_dem.contacts.grain_order`; also done at the first
            step; off the CPU at the first step only); ``0`` keeps them in
            the order they were added. Snapshots,
            checkpoints and errors always use the order they were added in.

    Walls and grains may be added in any order before the first ``step``;
    the fields are allocated and the kernels compiled then.
    """

    def __init__(self, material: Material | None = None, effects: Effects | None = None,
                 dt: float | None = None, precision: str = "f64", periodic=None,
                 skin: float | None = None, contacts_per_grain: int | None = None, origin=None,
                 sort_every: int = 10000):
        material = Material() if material is None else material
        effects = Effects() if effects is None else effects
        if not isinstance(material, Material):
            raise TypeError(f"material must be a taichi_dem.Material, got {type(material).__name__}")
        if not isinstance(effects, Effects):
            raise TypeError(f"effects must be a taichi_dem.Effects, got {type(effects).__name__}")
        self.material = material
        self.effects = effects
        self.precision = choice("precision", precision, tuple(PRECISIONS))
        self.dt = timestep.check_dt(timestep.dt_fraction(material, 50.0, effects=effects) if dt is None else dt,
                                    material, effects)
        parse_periodic(periodic)  # validate now, allocate later
        self.periodic_spec = None if periodic is None else dict(periodic)
        if skin is not None and real("skin", skin) < 0:
            raise ValueError(f"skin must be >= 0 [m], got {skin!r}")
        self.skin_request = skin
        self.origin_request = None if origin is None else finite_vector("origin", origin)
        self.contacts_per_grain = None
        if contacts_per_grain is not None:
            self.contacts_per_grain = count("contacts_per_grain", contacts_per_grain)
            if self.contacts_per_grain < 1:
                raise ValueError("contacts_per_grain must be >= 1")
        self.sort_every = count("sort_every", sort_every)
        self.walls: list = []
        self.drums = DrumMotion()      # the drums' speeds and turns, by wall index
        self._chunks: list = []
        self._built = False
        _LIVE.add(self)
        self._resuming = False        # set by checkpoint.load: no start-up checks on a continued state
        self._pool_slots = None       # the pool's slots at the build (a resumed run: the saved run's)
        self.steps = 0
        self.contacts = None           # the neighbour list (grid + contact pool), made by build

    # ---------------------------------------------------------------- set-up
    def add_wall(self, wall) -> int:
        """Add a :class:`PlaneWall`, :class:`Drum` or :class:`MeshWall`; return its index."""
        if not isinstance(wall, WALL_TYPES):
            raise TypeError(f"wall must be a PlaneWall, Drum or MeshWall, got {type(wall).__name__}")
        self._require_not_built("add_wall")
        if isinstance(wall, MeshWall) and self.periodic_spec:
            raise ValueError("a MeshWall cannot be used with periodic axes (its triangles have no "
                             "periodic images); close the domain with the mesh instead")
        own = [m for m in wall.surface_materials if m is not None]
        for m in own:
            check_wall_material(m, self.material)
        timestep.check_dt(self.dt, self.material, self.effects, walls=own)
        self.walls.append(wall)
        k = len(self.walls) - 1
        if isinstance(wall, (Drum, MeshWall)) or (isinstance(wall, PlaneWall) and wall.turns):
            self.drums.add(k, wall.angular_velocity)
        return k

    def add_particles(self, position, velocity=None, angular_velocity=None, radius=None) -> slice:
        """Add N grains; return the slice of their indices.

        Args:
            position: (N, 3) centres [m].
            velocity, angular_velocity: (N, 3) [m/s], [rad/s] (default zero).
            radius: scalar or (N,) [m] (default ``material.radius``).
        """
        self._require_not_built("add_particles")
        pos = points("position", position)
        n = pos.shape[0]
        vel = np.zeros_like(pos) if velocity is None else points("velocity", velocity, n)
        spin = np.zeros_like(pos) if angular_velocity is None else points("angular_velocity", angular_velocity, n)
        rad = radii("radius", radius, n, self.material.radius)
        start = self.n_particles
        self._chunks.append((pos, vel, spin, np.zeros_like(pos), rad))
        return slice(start, start + n)

    def set_material(self, material: Material):
        """Replace the contact coefficients (e.g. after a settling phase with strong damping).

        Density and radius must stay the same (they fixed the masses); ``dt``
        is checked against the new stability bound.
        """
        if not isinstance(material, Material):
            raise TypeError(f"material must be a taichi_dem.Material, got {type(material).__name__}")
        for name in ("density", "radius"):
            if getattr(material, name) != getattr(self.material, name):
                raise ValueError(f"set_material cannot change {name} (it fixed the grain masses)")
        r_min = min(float(c[4].min()) for c in self._chunks) if self._chunks else None
        timestep.check_dt(self.dt, material, self.effects, radius=r_min, walls=self._wall_materials())
        self.material = material
        if self._built:
            self._write_coefficients()

    def set_drum_speed(self, wall: int, angular_velocity: float):
        """Set the angular velocity [rad/s] of the drum, mesh wall or plane with an axis added as
        wall index ``wall``."""
        omega = self.drums.set_speed(wall, angular_velocity, self.steps, self.dt)
        if self._built and wall in self._drum_order:
            self._wall_set.set_omega(self._drum_order[wall], omega)
        elif self._built:
            self._write_wall_motion()

    def drum_speed(self, wall: int) -> float:
        """Angular velocity [rad/s] of drum (or mesh wall) ``wall``."""
        self.drums.check(wall)
        return self.drums.speeds[wall]

    def drum_angle(self, wall: int) -> float:
        """Angle [rad] the drum (or mesh wall) ``wall`` has turned through since the start."""
        return self.drums.angle(wall, self.steps, self.dt)

    def _wall_materials(self) -> list:
        """The walls' own materials (of the surfaces that have one)."""
        return [m for w in self.walls for m in w.surface_materials if m is not None]

    def _require_not_built(self, what):
        if self._built:
            raise RuntimeError(f"{what} must come before the first step()")

    @property
    def n_particles(self) -> int:
        return sum(len(c[0]) for c in self._chunks)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.steps * self.dt

    # ---------------------------------------------------------------- build
    def build(self):
        """Allocate the fields and build the neighbour lists (done by the first step)."""
        if self._built:
            return
        if getattr(self, "_destroyed", False):
            raise RuntimeError("this simulation was destroyed: its fields are gone")
        n = self.n_particles
        if n == 0:
            raise ValueError("add_particles before stepping: the simulation has no grains")
        build.build_fields(self)

    def _reset_flags(self):
        """Clear the step flags and the workers' barrier counters (after the fields were
        written from the host: see build); on the CPU a host write, else a kernel."""
        flags = [(self._bad_grain, self.state.n), (self._rebuild_flag, 0), (self._steps_done, 0)]
        if not host_copies.write_through_views(flags + self._team.cleared()):
            step_kernels.clear_flags(self)

    @staticmethod
    def _workers_for(n: int) -> int:
        """CPU workers for n grains: one per thread, one for scenes too small to share."""
        return 1 if n < backend.WORKERS_FROM else team_size(backend.cpu_threads())

    def _write_wall_motion(self):
        """The mesh walls' and turning planes' speeds, and their angles now (where the next
        launch starts)."""
        for motion, walls in ((self._meshes, self._mesh_walls), (self._plane_motion, self._turning_planes)):
            if motion.n:
                motion.load(self.origin, [self.drums.speeds[k] for k in walls],
                            [self.drums.turns[k] for k in walls], self.steps)

    def _write_coefficients(self):
        self._coefs.write(self.material, self.dt, self.skin, self.effects.gravity)

    @property
    def pool(self):
        """The contact pool (:class:`taichi_dem.contacts.pool.ContactPool`) once built."""
        return self.contacts.pool

    @property
    def rebuilds(self) -> int:
        """Neighbour-list builds so far."""
        return 0 if self.contacts is None else self.contacts.rebuilds

    @rebuilds.setter
    def rebuilds(self, value: int):
        self.contacts.rebuilds = value

    def _restore_contacts(self, count_, partner, history: dict, wall_history: dict, mesh_lists=()):
        """Saved contact lists and wall histories back in place, the lists rebuilt from the
        current positions carrying their history (``history`` / ``wall_history``: arrays by
        name, ``xi_t``, ``theta_r``, ``theta_tw``; ``mesh_lists``: per mesh wall,
        ``(count, feature, history)``)."""
        host_copies.write((getattr(self._wall_set, name), values) for name, values in wall_history.items())
        self._write_wall_motion()
        self.contacts.restore(count_, partner, history, mesh_lists)

    def _sort(self, always: bool = False):
        """Put the grains back in cell order now (``step`` does it every ``sort_every`` steps);
        ``always``: renumber them even when they are in order (compiles all a re-sort uses)."""
        self._order.renew(self.state, self._wall_set, self.contacts, always)

    @property
    def _ids(self) -> np.ndarray:
        """Per field index, the index the grain there was added as."""
        return self._order.ids

    @_ids.setter
    def _ids(self, ids):
        self._order.ids = np.asarray(ids)

    def destroy(self):
        """Free the simulation's fields (Taichi memory and SNode trees); it cannot step after.

        Taichi's CPU runtime holds at most 512 field trees at once (a simulation uses up to
        five), and fields are otherwise kept until the process ends: a script or sweep that
        builds many simulations in one process should destroy each one it is done with."""
        if not self._built:
            return
        for holder in (self.contacts, self._wall_set.parameters, self._meshes, self._plane_motion, self._coefs,
                       self._group):
            if holder is not None:
                holder.destroy()
        self._built = False
        self._destroyed = True

    def save(self, path: str):
        """Write the full state (grains, walls and their motion, effects, material, time,
        contact histories) to one file, atomically; ``Simulation.load(path)`` resumes it."""
        checkpoint.write(self.state_dict(), path)

    @classmethod
    def load(cls, path: str) -> "Simulation":
        """The simulation saved by ``save(path)``, ready to step."""
        return cls.from_state_dict(checkpoint.read(path))

    def state_dict(self) -> dict:
        """``{"config": JSON-able values, "arrays": numpy arrays}``: everything needed to
        continue this run (see :mod:`taichi_dem.engine.state_dict`); ``from_state_dict`` resumes it."""
        return state_dict.state_dict(self)

    @classmethod
    def from_state_dict(cls, state: dict) -> "Simulation":
        """The simulation a :meth:`state_dict` describes, ready to step (bit for bit the same
        continuation as the original's)."""
        sim = cls(**state_dict.constructor_arguments(state))
        state_dict.restore(sim, state)
        return sim

    # ---------------------------------------------------------------- step
    def step(self, n: int = 1):
        """Advance ``n`` time steps."""
        host_stepper.step(self, count("n", n))

    # ---------------------------------------------------------------- output
    def touching_pairs(self) -> int:
        """Number of grain pairs in contact now (each pair once)."""
        self.build()
        return int(count_touching(self.state, self.pool, self.periodic))

    def snapshot(self) -> dict:
        """Float64 numpy copies of the state: "position", "velocity",
        "angular_velocity", "angle" (N, 3), "radius" (N,), and, once stepped,
        "force" and "torque" (N, 3) of the last step."""
        if not self._built:
            pos, vel, spin, angle, rad = (np.concatenate(a) if self._chunks else np.zeros((0, 3))
                                          for a in zip(*self._chunks)) if self._chunks else \
                (np.zeros((0, 3)),) * 4 + (np.zeros(0),)
            return {"position": pos, "velocity": vel, "angular_velocity": spin, "angle": angle, "radius": rad}
        snap = self.state.to_numpy()
        snap["position"] += self.origin
        return {name: self._order.as_added(values) for name, values in snap.items()}
