"""Simulation: built once from (material, effects, walls, grains), then stepped.

Data flows one way: parameters -> particles -> contacts -> forces ->
integrate. Everything the scene does not ask for (tangential friction, a
rolling model, gravity, walls, periodic axes) is a compile-time ``ti.static``
branch that is never compiled and whose fields are never allocated.
"""

import weakref

import numpy as np
import taichi as ti

from . import backend, reorder, resume, stepping, timestep
from .coefficients import CoefficientTable
from .backend import serial_below
from ._validate import choice, count, finite_vector, points, radii, real
from .contacts.neighbours import NeighbourList, count_touching
from .drum_motion import DrumMotion
from .fields import FieldGroup
from .material import Effects, Material
from .mesh_geometry import MeshSet
from .mesh_wall import MeshWall
from .periodic import Periodic, parse_periodic
from .startup_checks import check_inside_walls, warn_initial_overlaps
from .state import ParticleState
from .wall_motion import Turning
from .walls import WALL_TYPES, Drum, PlaneWall, WallSet, check_wall_material
from .workers import WorkerTeam, team_size

PRECISIONS = {"f32": ti.f32, "f64": ti.f64}
_LIVE = weakref.WeakSet()     # every Simulation made in this process (for destroy_all)
MAX_STEPS_PER_LAUNCH = 1 << 20   # CPU: steps one worker launch may run (its count must fit the i32 result)


def destroy_all():
    """Destroy every simulation of this process (see :meth:`Simulation.destroy`)."""
    for sim in list(_LIVE):
        sim.destroy()


class NonFiniteStateError(FloatingPointError):
    """The state went non-finite; the message names the step, the grain and the quantity."""


@ti.data_oriented
class Simulation:
    """A DEM simulation of spherical grains with the Voigt contact model.

    Args:
        material: :class:`Material` (default: Table 1).
        effects: :class:`Effects` (default: everything on, gravity -z).
        dt: time step [s] (default ``t_c / 50`` of two default grains); must be
            below the stability bound (:func:`taichi_dem.timestep.critical_dt`).
        precision: ``"f32"`` or ``"f64"``.
        periodic: periodic axes, e.g. ``{"x": (0.0, 0.022)}``, or ``None``.
        skin: Verlet skin [m] (default 0.2 x the smallest radius): the lists
            hold pairs within ``R_i + R_j + skin`` and are rebuilt when a grain
            has moved ``skin / 2``. ``0`` rebuilds every step.
        contacts_per_grain: initial capacity of each grain's half list of
            partners (j > i; it grows on demand).
        origin: point [m] the fields store positions relative to (default: the
            centroid of the grains at the first step). Snapshots and walls use
            world coordinates; the offset keeps f32 precise far from (0, 0, 0).
        sort_every: steps between renewals of the grains' order in memory
            (cell order, :mod:`taichi_dem.reorder`; also done at the first
            step; off the CPU at the first step only); ``0`` keeps them in
            the order they were added. Snapshots,
            checkpoints and errors always use the order they were added in.

    Walls and grains may be added in any order before the first ``step``;
    the fields are allocated and the kernels compiled then.
    """

    def __init__(self, material: Material | None = None, effects: Effects | None = None,
                 dt: float | None = None, precision: str = "f64", periodic=None,
                 skin: float | None = None, contacts_per_grain: int = 8, origin=None,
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
        backend.ensure_initialized()
        pos, vel, spin, angle, rad = (np.concatenate(a) for a in zip(*self._chunks))
        r_min, r_max = float(rad.min()), float(rad.max())
        if not self._resuming:
            check_inside_walls(self.walls, pos, rad)
        self.origin = np.asarray(self.origin_request if self.origin_request is not None else pos.mean(axis=0))
        timestep.check_dt(self.dt, self.material, self.effects, radius=r_min, walls=self._wall_materials())
        self.skin = 0.2 * r_min if self.skin_request is None else float(self.skin_request)
        cell_size = 2.0 * r_max + self.skin
        # grains in cell order (a resumed run gets its saved order from the checkpoint)
        self._order = reorder.GrainOrder(n, cell_size, (a in (self.periodic_spec or {}) for a in "xyz"))
        if self.sort_every and not self._resuming:
            pos, vel, spin, angle, rad = self._order.start((pos, vel, spin, angle, rad))
        self.real = PRECISIONS[self.precision]
        self._on_cpu = backend.on_cpu()
        workers = self._workers_for(n) if self._on_cpu else 1     # checked before the fields are declared
        self._coefs = CoefficientTable(self.material, self.walls, self.effects)
        # the meshes' fields first, in trees of their own (written as they are made)
        self._mesh_walls = [k for k, w in enumerate(self.walls) if isinstance(w, MeshWall)]
        self._meshes = MeshSet([self.walls[k] for k in self._mesh_walls], cell_size, self.real,
                               [self._coefs.wall_rows[k][0] for k in self._mesh_walls])
        self._turning_planes = [k for k, w in enumerate(self.walls) if isinstance(w, PlaneWall) and w.turns]
        self._plane_motion = Turning([self.walls[k] for k in self._turning_planes], self.real)
        g = self._group = FieldGroup()
        self.state = ParticleState(g, n, self.real)
        self._wall_set = WallSet(g, self.walls, n, self.real, self.effects, self._coefs.wall_rows,
                                 self._plane_motion)
        self._drum_order = {k: m for m, k in enumerate(
            k for k, w in enumerate(self.walls) if isinstance(w, Drum))}
        self.periodic = Periodic(g, self.periodic_spec, self.real, origin=self.origin)
        self._rebuild_flag = g.scalar(ti.i32)
        self._bad_grain = g.scalar(ti.i32)
        self._steps_done = g.scalar(ti.i32)
        self._active = g.scalar(ti.i32)              # GPU queue: 1 while the queued steps run
        self._device_rebuilds = g.scalar(ti.i32)     # GPU queue: rebuilds the device ran
        self._team = WorkerTeam(g, workers)
        g.finalize()
        self.coef = self._coefs.allocate(self.real)
        self.state.load(pos - self.origin, vel, spin, angle, rad, self.material.density)
        self._wall_set.load(origin=self.origin)
        for k, m in self._drum_order.items():
            self._wall_set.set_omega(m, self.drums.speeds[k])
        self._write_wall_motion()
        self.periodic.load()
        self._write_coefficients()
        self._reset_flags()
        # renew the order during the run on the CPU only: on Vulkan, writing a grain field from
        # the host (as a re-sort does) has overwritten the step flags of its field tree
        self._resort_every = self.sort_every if self._on_cpu else 0
        self._check_every = 8         # GPU: steps queued between rebuild launches (adapted per queue)
        self._serial = n <= serial_below()
        self.contacts = NeighbourList(self.state, self.periodic, self.effects, cell_size, self.skin,
                                      self.contacts_per_grain, self._serial, meshes=self._meshes,
                                      coef=self.coef)
        self._built = True
        self.contacts.rebuild(save_old=True)
        if not self._resuming:
            warn_initial_overlaps(self.pool, self.state.to_numpy(), self.periodic, ids=self._ids)

    def _reset_flags(self):
        """Clear the step flags (after the fields were written from the host: see build)."""
        self._bad_grain[None] = self.n_particles
        for flag in (self._rebuild_flag, self._steps_done):
            flag[None] = 0
        self._team.reset()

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
        for name, values in wall_history.items():
            getattr(self._wall_set, name).from_numpy(values)
        self._write_wall_motion()
        self.contacts.restore(count_, partner, history, mesh_lists)

    def _sort(self):
        """Put the grains back in cell order now (``step`` does it every ``sort_every`` steps)."""
        self._order.renew(self.state, self._wall_set, self.contacts)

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
        for holder in (self.contacts, self._wall_set._params, self._meshes, self._plane_motion, self._coefs,
                       self._group):
            if holder is not None:
                holder.destroy()
        self._built = False
        self._destroyed = True

    def save(self, path: str):
        """Write the full state (grains, walls and their motion, effects, material, time,
        contact histories) to one file, atomically; ``Simulation.load(path)`` resumes it."""
        from .io import checkpoint
        checkpoint.save(self, path)

    @classmethod
    def load(cls, path: str) -> "Simulation":
        """The simulation saved by ``save(path)``, ready to step."""
        from .io import checkpoint
        return checkpoint.load(path)

    def state_dict(self) -> dict:
        """``{"config": JSON-able values, "arrays": numpy arrays}``: everything needed to
        continue this run (see :mod:`taichi_dem.resume`); ``from_state_dict`` resumes it."""
        return resume.state_dict(self)

    @classmethod
    def from_state_dict(cls, state: dict) -> "Simulation":
        """The simulation a :meth:`state_dict` describes, ready to step (bit for bit the same
        continuation as the original's)."""
        return resume.from_state_dict(state)

    # ---------------------------------------------------------------- step
    def step(self, n: int = 1):
        """Advance ``n`` time steps."""
        n = count("n", n)
        self.build()
        remaining = n
        while remaining > 0:
            batch = min(remaining, MAX_STEPS_PER_LAUNCH)
            if self._resort_every:  # stop at the next multiple of sort_every, whatever the rebuilds
                batch = min(batch, self._resort_every - self.steps % self._resort_every)
            if self._on_cpu:
                code = stepping.advance_workers(self, self.pool, self.contacts.mesh_lists, batch)
                if code < 0:
                    raise RuntimeError("the CPU workers' barrier gave up (a worker had no thread); "
                                       "set TAICHI_DEM_CPU_WORKERS=0 to step on one thread")
            else:
                code = self._advance_queued(batch)
            done = code >> 2
            self.steps += done
            remaining -= done
            self._write_wall_motion()
            if code & stepping.NONFINITE:
                self._raise_nonfinite()
            if self._resort_every and self.steps % self._resort_every == 0:
                self._sort()
            elif code & stepping.REBUILD:
                # on the GPU the lists were rebuilt but did not fit: grow the pool from the
                # lists saved before that rebuild
                self.contacts.rebuild(save_old=self._on_cpu)

    def _advance_queued(self, batch: int) -> int:
        """Up to ``batch`` steps queued on the GPU, a rebuild launch after every
        ``_check_every`` of them and at the end; one read-back."""
        stepping.queue_start(self)
        grid, pool = self.contacts.grid, self.pool
        queued = min(batch, stepping.GPU_QUEUE)
        while queued > 0:
            for _ in range(min(self._check_every, queued)):
                stepping.advance_queued(self, pool, self.contacts.mesh_lists)
            queued -= self._check_every
            stepping.rebuild_queued(self, grid, pool, self.contacts.mesh_lists)
        code = stepping.queue_result(self)
        done, rebuilds = (code >> 2) & 0x3FFF, code >> 16
        self.contacts.rebuilds += rebuilds
        # steps skipped after a rebuild is asked for: about half the check interval, so keep
        # it near an eighth of the steps between rebuilds
        self._check_every = max(1, min(stepping.GPU_CHECK_MAX, done // (8 * rebuilds) if rebuilds
                                       else 2 * self._check_every))
        return code & 0xFFFF

    def _raise_nonfinite(self):
        i = int(self._ids[int(self._bad_grain[None])])
        snap = self.snapshot()
        bad = [q for q in ("position", "velocity", "angular_velocity", "force", "torque")
               if not np.all(np.isfinite(snap[q][i]))]
        raise NonFiniteStateError(
            f"non-finite state at step {self.steps} (t = {self.time:.6g} s): grain {i} has "
            f"non-finite {', '.join(bad) or 'state'} (position {snap['position'][i].tolist()}); "
            f"check dt against the stability bound and the initial overlaps")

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
