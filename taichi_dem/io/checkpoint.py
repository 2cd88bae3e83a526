"""Checkpoints: a simulation's ``state_dict`` in one .npz file, written atomically.

The configuration goes in as JSON (key ``config``, with the format name), the
arrays under their own names (see :mod:`taichi_dem.resume`, which says what is
kept and why a resumed run follows the uninterrupted one bit for bit).
"""
import json

import numpy as np

from .atomic import atomic_path

FORMAT = "taichi_dem checkpoint 1"


def save(sim, path: str):
    """Write ``sim`` (built or not yet stepped) to ``path`` (.npz)."""
    state = sim.state_dict()
    config = {"format": FORMAT, **state["config"]}
    with atomic_path(path, ".npz") as tmp:
        np.savez(tmp, config=np.array(json.dumps(config)), **state["arrays"])


def load(path: str):
    """A :class:`Simulation` in the state saved at ``path``, ready to step."""
    from ..simulation import Simulation

    with np.load(path, allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    config = json.loads(str(data.pop("config"))) if "config" in data else {}
    if config.pop("format", None) != FORMAT:
        raise ValueError(f"{path} is not a {FORMAT!r} file")
    return Simulation.from_state_dict({"config": config, "arrays": data})
