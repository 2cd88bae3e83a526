"""Building a simulation: its fields allocated and loaded, its neighbour lists made.

``build_fields(sim)`` runs once, at the first step (or ``Simulation.build``): the
grains in cell order, every field tree declared (the mesh walls' and the turning
planes' first, each in trees of their own, then the grains, wall histories,
periodic box and step flags), the state, walls and coefficients written, the CPU
workers or the GPU queue set up, and the first neighbour lists built.
"""
import numpy as np
import taichi as ti

from ..core import backend
from . import host_stepper
from ..contacts import grain_order
from ..model import timestep
from ..core.backend import serial_below
from ..model.coefficients import CoefficientTable
from ..contacts.mesh_list import MeshContactList
from ..contacts.neighbours import NeighbourList
from ..contacts.pool import pool_start_size
from ..core.field_groups import FieldGroup, share_copy_kernels
from ..walls.mesh_fields import MeshSet
from ..walls.mesh_wall import MeshWall
from ..core.periodic_box import Periodic
from .startup_checks import check_inside_walls, warn_fast_math, warn_initial_overlaps
from ..core.particles import ParticleState
from ..walls.rotation_fields import Turning
from ..walls.plane_and_drum import Drum, PlaneWall
from ..walls.wall_fields import WallSet
from ..core.workers import WorkerTeam

PRECISIONS = {"f32": ti.f32, "f64": ti.f64}


def build_fields(sim):
    """Allocate and load ``sim``'s fields and build its neighbour lists (``sim.build``)."""
    n = sim.n_particles
    backend.ensure_initialized()
    warn_fast_math()
    pos, vel, spin, angle, rad = (np.concatenate(a) for a in zip(*sim._chunks))
    r_min, r_max = float(rad.min()), float(rad.max())
    if not sim._resuming:
        check_inside_walls(sim.walls, pos, rad)
    sim.origin = np.asarray(sim.origin_request if sim.origin_request is not None else pos.mean(axis=0))
    timestep.check_dt(sim.dt, sim.material, sim.effects, radius=r_min, walls=sim._wall_materials())
    sim.skin = 0.2 * r_min if sim.skin_request is None else float(sim.skin_request)
    cell_size = 2.0 * r_max + sim.skin
    # grains in cell order (a resumed run gets its saved order from the checkpoint)
    sim._order = grain_order.GrainOrder(n, cell_size, (a in (sim.periodic_spec or {}) for a in "xyz"))
    if sim.sort_every and not sim._resuming:
        pos, vel, spin, angle, rad = sim._order.start((pos, vel, spin, angle, rad))
    sim.real = PRECISIONS[sim.precision]
    sim._on_cpu = backend.on_cpu()
    workers = sim._workers_for(n) if sim._on_cpu else 1     # checked before the fields are declared
    sim._coefs = CoefficientTable(sim.material, sim.walls, sim.effects)
    # the meshes' fields first, in trees of their own (written as they are made)
    sim._mesh_walls = [k for k, w in enumerate(sim.walls) if isinstance(w, MeshWall)]
    sim._meshes = MeshSet([sim.walls[k] for k in sim._mesh_walls], cell_size, sim.real,
                           [sim._coefs.wall_rows[k][0] for k in sim._mesh_walls])
    sim._turning_planes = [k for k, w in enumerate(sim.walls) if isinstance(w, PlaneWall) and w.turns]
    sim._plane_motion = Turning([sim.walls[k] for k in sim._turning_planes], sim.real)
    g = sim._group = FieldGroup()
    sim.state = ParticleState(g, n, sim.real)
    sim._wall_set = WallSet(g, sim.walls, n, sim.real, sim.effects, sim._coefs.wall_rows,
                             sim._plane_motion)
    sim._drum_order = {k: m for m, k in enumerate(
        k for k, w in enumerate(sim.walls) if isinstance(w, Drum))}
    sim.periodic = Periodic(g, sim.periodic_spec, sim.real, origin=sim.origin)
    sim._rebuild_flag = g.scalar(ti.i32)
    sim._bad_grain = g.scalar(ti.i32)
    sim._steps_done = g.scalar(ti.i32)
    sim._active = g.scalar(ti.i32)              # GPU queue: 1 while the queued steps run
    sim._device_rebuilds = g.scalar(ti.i32)     # GPU: rebuilds the device ran in the last queue
    sim._team = WorkerTeam(g, workers)
    g.finalize()
    sim.coef = sim._coefs.allocate(sim.real)
    # the coefficients and the walls' parameters (two small trees) through one copy kernel
    # (off the CPU: on it, host copies go through views of the fields' memory)
    share_copy_kernels([sim._coefs.group, sim._wall_set.parameters])
    # renew the order during the run on the CPU only: on Vulkan, writing a grain field from
    # the host (as a re-sort does) has overwritten the step flags of its field tree
    sim._resort_every = sim.sort_every if sim._on_cpu else 0
    sim._check_every = 8         # GPU: steps queued between rebuild launches (adapted per queue)
    sim._serial = n <= serial_below()
    rows, slots = pool_start_size(n, sim.contacts_per_grain, sim._pool_slots)
    # each mesh list sized on the host for the features within reach now (a grain at the centre
    # of a fanned end cap lists its 64 faces and their spokes): a list that grows compiles the
    # kernels that build and read it again, and a team's step kernel holds them
    mesh_capacities = [MeshContactList.capacity_for(int(w.features_within(pos, rad + sim.skin, cell_size)
                                                        .max(initial=0)))
                       for w in sim._meshes.walls]
    sim.contacts = NeighbourList(sim.state, sim.periodic, sim.effects, cell_size, sim.skin,
                                  rows, sim._serial, meshes=sim._meshes, coef=sim.coef, slots=slots,
                                  mesh_capacities=mesh_capacities)
    # written once every tree is declared: on the CPU the first host copy looks up where the
    # fields of all of them lie, in one kernel
    sim.state.load(pos - sim.origin, vel, spin, angle, rad, sim.material.density)
    sim._wall_set.load(origin=sim.origin)
    for k, m in sim._drum_order.items():
        sim._wall_set.set_omega(m, sim.drums.speeds[k])
    sim._write_wall_motion()
    sim.periodic.load()
    sim._write_coefficients()
    sim._reset_flags()
    if sim._on_cpu and workers > 1:
        sim.contacts.launch_rebuild = host_stepper.launch_rebuild_of(sim)
    sim._built = True
    sim.contacts.rebuild(save_old=True)
    if not sim._resuming:
        warn_initial_overlaps(sim.pool, sim.state.to_numpy(), sim.periodic, ids=sim._ids)
