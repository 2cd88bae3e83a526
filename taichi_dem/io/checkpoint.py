"""Checkpoints: the full state of a simulation in one .npz file, written atomically.

What is saved: the configuration (material, effects, dt, precision, periodic
box, skin, origin, walls, the drums' speeds and angles, step count) as JSON,
the grain fields in the simulation's own precision (positions relative to
its origin, so nothing is rounded) in their order in memory with the
indices the grains were added as, the contact lists with their history,
and the wall-contact histories. Loading rebuilds the neighbour lists from the
saved positions and carries the saved histories into them. Forces sum only
touching pairs, in partner order, whatever the rebuild schedule, so a resumed
run follows the uninterrupted one bit for bit.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from ..contacts.pool import ContactPool
from ..state import ParticleState
from .atomic import atomic_path

_HISTORIES = ContactPool.HISTORIES
_STATE = ParticleState.FIELDS

FORMAT = "taichi_dem checkpoint 1"


def _wall_dict(wall) -> dict:
    return {"type": type(wall).__name__, **dataclasses.asdict(wall)}


def save(sim, path: str):
    """Write ``sim`` (built or not yet stepped) to ``path`` (.npz)."""
    sim.build()
    cfg = {
        "format": FORMAT,
        "material": dataclasses.asdict(sim.material),
        "effects": dataclasses.asdict(sim.effects),
        "dt": sim.dt, "precision": sim.precision, "periodic": sim.periodic_spec,
        "skin": sim.skin_request, "capacity": sim.pool.capacity, "origin": sim.origin.tolist(),
        "walls": [_wall_dict(w) for w in sim.walls],
        "drum_speed": {str(k): v for k, v in sim._drum_speed.items()},
        "drum_angle": {str(k): sim.drum_angle(k) for k in sim._drum_turn},
        "drum_turn": {str(k): list(v) for k, v in sim._drum_turn.items()},
        "steps": sim.steps, "rebuilds": sim.rebuilds, "sort_every": sim.sort_every,
    }
    arrays = {f"state_{name}": getattr(sim.state, name).to_numpy() for name in _STATE}
    arrays["state_ids"] = sim._ids
    pool = sim.pool
    arrays["pool_count"] = pool.count.to_numpy()
    arrays["pool_partner"] = pool.partner.to_numpy()
    for name in _HISTORIES:
        if getattr(pool, name) is not None:
            arrays[f"pool_{name}"] = getattr(pool, name).to_numpy()
        if getattr(sim._wall_set, name) is not None:
            arrays[f"wall_{name}"] = getattr(sim._wall_set, name).to_numpy()
    with atomic_path(path, ".npz") as tmp:
        np.savez(tmp, config=np.array(json.dumps(cfg)), **arrays)


def load(path: str):
    """A :class:`Simulation` in the state saved at ``path``, ready to step."""
    from ..material import Effects, Material
    from ..simulation import Simulation
    from ..walls import Drum, PlaneWall

    with np.load(path, allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    cfg = json.loads(str(data["config"]))
    if cfg.get("format") != FORMAT:
        raise ValueError(f"{path} is not a {FORMAT!r} file")
    effects = cfg["effects"]
    if effects["gravity"] is not None:
        effects["gravity"] = tuple(effects["gravity"])
    periodic = None if cfg["periodic"] is None else {k: tuple(v) for k, v in cfg["periodic"].items()}
    sim = Simulation(Material(**cfg["material"]), Effects(**effects), dt=cfg["dt"],
                     precision=cfg["precision"], periodic=periodic, skin=cfg["skin"],
                     contacts_per_grain=cfg["capacity"], origin=cfg["origin"],
                     sort_every=cfg.get("sort_every", 0))
    kinds = {"PlaneWall": PlaneWall, "Drum": Drum}
    for w in cfg["walls"]:
        w = dict(w)
        for key in ("material", "end_wall_material"):
            if w.get(key) is not None:
                w[key] = Material(**w[key])
        sim.add_wall(kinds[w.pop("type")](**w))
    for k, v in cfg["drum_speed"].items():
        sim.set_drum_speed(int(k), v)
    state = {name: data[f"state_{name}"] for name in _STATE}
    sim.add_particles(state["position"].astype(np.float64) + np.asarray(cfg["origin"]),
                      radius=state["radius"].astype(np.float64))
    sim._resuming = True
    sim.build()
    sim._ids = data["state_ids"] if "state_ids" in data else np.arange(len(state["radius"]))
    for name in _STATE:
        getattr(sim.state, name).from_numpy(state[name])
    sim.periodic.load()          # on Vulkan the host writes above have overwritten the tree's
    sim._reset_flags()           # other fields: write the box and the flags again
    sim._restore_contacts(data["pool_count"], data["pool_partner"],
                          {h: data[f"pool_{h}"] for h in _HISTORIES if f"pool_{h}" in data},
                          {h: data[f"wall_{h}"] for h in _HISTORIES if f"wall_{h}" in data})
    sim.steps = cfg["steps"]
    sim.rebuilds = cfg["rebuilds"]
    turns = cfg.get("drum_turn") or {k: (v, cfg["steps"]) for k, v in cfg["drum_angle"].items()}
    sim._drum_turn = {int(k): (float(a), int(s)) for k, (a, s) in turns.items()}
    return sim
