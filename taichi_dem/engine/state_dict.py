"""Everything a simulation needs to continue, as plain data: ``state_dict`` and back.

``state_dict(sim)`` is ``{"config": {...}, "arrays": {...}}``: the configuration
(material, effects, dt, precision, periodic box, skin, origin, walls, the drums'
speeds and angles, step count, sort interval) as JSON-able values, and the
arrays: the grain fields in the simulation's own precision and order in memory
(positions relative to its origin, so nothing is rounded) with the indices the
grains were added as, the contact lists with their history, and the
wall-contact histories. ``restore`` rebuilds the neighbour lists from
the saved positions and carries the saved histories into them. Forces sum the
touching pairs (a listed pair that does not touch adds an exact zero), in partner
order, whatever the rebuild schedule, so a resumed
run follows the uninterrupted one bit for bit. :mod:`taichi_dem.io.checkpoint`
writes the dict to a file.
"""
import dataclasses

import numpy as np

from ..core import host_copies
from ..contacts.pool import ContactPool
from ..model.material import Effects, Material
from ..core.particles import ParticleState
from ..walls.plane_and_drum import wall_from_record, wall_record


def state_dict(sim) -> dict:
    """The state of ``sim`` (built first if it was not yet stepped)."""
    sim.build()
    config = {
        "material": dataclasses.asdict(sim.material),
        "effects": dataclasses.asdict(sim.effects),
        "dt": sim.dt, "precision": sim.precision, "periodic": sim.periodic_spec,
        "skin": sim.skin_request, "capacity": sim.pool.capacity, "slots": sim.pool.slots,
        "origin": sim.origin.tolist(),
        "walls": [wall_record(w) for w in sim.walls],
        "drum_speed": {str(k): v for k, v in sim.drums.speeds.items()},
        "drum_angle": {str(k): sim.drum_angle(k) for k in sim.drums.turns},
        "drum_turn": {str(k): list(v) for k, v in sim.drums.turns.items()},
        "steps": sim.steps, "rebuilds": sim.rebuilds, "sort_every": sim.sort_every,
    }
    # the grains and their wall histories in one copy
    walls = [name for name in ContactPool.HISTORIES if getattr(sim._wall_set, name) is not None]
    keys = [f"state_{name}" for name in ParticleState.FIELDS] + [f"wall_{name}" for name in walls]
    fields = [getattr(sim.state, name) for name in ParticleState.FIELDS]
    arrays = dict(zip(keys, host_copies.read(fields + [getattr(sim._wall_set, name) for name in walls])))
    arrays["state_ids"] = sim._ids
    count, partner, history = sim.contacts.lists()
    arrays["pool_count"], arrays["pool_partner"] = count, partner
    arrays |= {f"pool_{name}": values for name, values in history.items()}
    for w, (count, feature, history) in enumerate(sim.contacts.mesh_list_arrays()):
        arrays[f"mesh{w}_count"] = count
        arrays[f"mesh{w}_feature"] = feature
        arrays |= {f"mesh{w}_{h}": v for h, v in history.items()}
    return {"config": config, "arrays": arrays}


def constructor_arguments(state: dict) -> dict:
    """The keyword arguments of ``Simulation(...)`` that :func:`state_dict` recorded in ``state``."""
    cfg = state["config"]
    effects = dict(cfg["effects"])
    if effects["gravity"] is not None:
        effects["gravity"] = tuple(effects["gravity"])
    periodic = None if cfg["periodic"] is None else {k: tuple(v) for k, v in cfg["periodic"].items()}
    return dict(material=Material(**cfg["material"]), effects=Effects(**effects), dt=cfg["dt"],
                precision=cfg["precision"], periodic=periodic, skin=cfg["skin"],
                contacts_per_grain=cfg["capacity"], origin=cfg["origin"], sort_every=cfg.get("sort_every", 0))


def restore(sim, state: dict):
    """Put ``sim``, just made from :func:`constructor_arguments` of ``state``, into the state
    :func:`state_dict` gave: its walls, grains, step count, turns and contact histories."""
    cfg, data = state["config"], state["arrays"]
    for record in cfg["walls"]:
        sim.add_wall(wall_from_record(record))
    for k, v in cfg["drum_speed"].items():
        sim.set_drum_speed(int(k), v)
    fields = {name: data[f"state_{name}"] for name in ParticleState.FIELDS}
    sim.add_particles(fields["position"].astype(np.float64) + np.asarray(cfg["origin"]),
                      radius=fields["radius"].astype(np.float64))
    sim._resuming = True
    sim._pool_slots = cfg.get("slots")     # the pool as it was (older checkpoints: capacity x N)
    sim.build()
    sim._ids = data["state_ids"] if "state_ids" in data else np.arange(len(fields["radius"]))
    sim.state.write(fields)
    sim.periodic.load()          # on Vulkan the host writes above have overwritten the tree's
    sim._reset_flags()           # other fields: write the box and the flags again
    # the step count and the turns first: the mesh lists are rebuilt where the meshes are now
    sim.steps = cfg["steps"]
    turns = cfg.get("drum_turn") or {k: (v, cfg["steps"]) for k, v in cfg["drum_angle"].items()}
    sim.drums.turns = {int(k): (float(a), int(s)) for k, (a, s) in turns.items()}
    meshes = []
    for w in range(sim._meshes.n):
        meshes.append((data[f"mesh{w}_count"], data[f"mesh{w}_feature"],
                       {h: data[f"mesh{w}_{h}"] for h in ContactPool.HISTORIES if f"mesh{w}_{h}" in data}))
    sim._restore_contacts(data["pool_count"], data["pool_partner"],
                          {h: data[f"pool_{h}"] for h in ContactPool.HISTORIES if f"pool_{h}" in data},
                          {h: data[f"wall_{h}"] for h in ContactPool.HISTORIES if f"wall_{h}" in data},
                          meshes)
    sim.rebuilds = cfg["rebuilds"]
