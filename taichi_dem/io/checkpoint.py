"""Checkpoints: a simulation's ``state_dict`` in one .npz file, written atomically.

The configuration goes in as JSON (key ``config``, with the format name), the
arrays under their own names (see :mod:`taichi_dem.engine.state_dict`, which says what is
kept and why a resumed run follows the uninterrupted one bit for bit).
"""
import json
import os
import zipfile

import numpy as np

from ..core.particles import ParticleState
from .atomic import atomic_path

FORMAT = "taichi_dem checkpoint 1"

#: The configuration entries every checkpoint of this format has (``slots``, ``sort_every``
#: and ``drum_turn`` came later: older checkpoints lack them and still load).
CONFIG_KEYS = ("material", "effects", "dt", "precision", "periodic", "skin", "capacity", "origin",
               "walls", "drum_speed", "drum_angle", "steps", "rebuilds")

#: What reading a file that is no .npz, or a damaged one, raises in numpy and zipfile.
_UNREADABLE = (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError)


def write(state: dict, path: str):
    """Write a simulation's ``state_dict`` to ``path`` (.npz)."""
    config = {"format": FORMAT, **state["config"]}
    with atomic_path(path, ".npz") as tmp:
        np.savez(tmp, config=np.array(json.dumps(config)), **state["arrays"])


def read(path: str) -> dict:
    """The ``state_dict`` saved at ``path`` (``Simulation.load`` continues from it).

    Raises FileNotFoundError when there is no file at ``path``, and ValueError naming
    ``path`` when it is not a checkpoint :func:`write` wrote: not an .npz file (a pickle,
    text, one .npy array), a truncated or damaged one, an .npz of other arrays, or a
    checkpoint that lacks entries this format has.
    """
    path = os.fspath(path)
    config, data = _read(path)
    missing = [k for k in CONFIG_KEYS if k not in config]
    if isinstance(config.get("walls"), list):
        missing += [k for k in _required_arrays(config["walls"]) if k not in data]
    if missing:
        raise ValueError(f"{path!r} is not a complete {FORMAT!r} file: it lacks "
                         f"{', '.join(map(repr, missing))} (damaged, or not written by Simulation.save)")
    return {"config": config, "arrays": data}


def _required_arrays(walls: list) -> list:
    """The arrays :func:`taichi_dem.engine.state_dict.restore` reads unconditionally, for a
    checkpoint with these wall records: the grain fields, the pair lists, and per mesh wall
    its list (histories and the grains' ids are optional: off effects, older files)."""
    meshes = sum(1 for w in walls if isinstance(w, dict) and w.get("type") == "MeshWall")
    return ([f"state_{name}" for name in ParticleState.FIELDS] + ["pool_count", "pool_partner"]
            + [f"mesh{w}_{a}" for w in range(meshes) for a in ("count", "feature")])


def _read(path: str):
    """``(config, arrays)`` of the checkpoint at ``path`` (the format entry checked and
    removed from the config), or the error saying why it is not one."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"checkpoint {path!r}: no such file")
    what = f"{path!r} is not a {FORMAT!r} file (an .npz written by Simulation.save)"
    # allow_pickle=False: a pickle (or any file that is neither .npz nor .npy) is refused by
    # numpy with a message that names neither the file nor what was expected
    try:
        archive = np.load(path, allow_pickle=False)
    except _UNREADABLE as e:
        raise ValueError(f"{what}: numpy cannot read it as .npz ({type(e).__name__}: {e})") from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise ValueError(f"{what}: it holds one numpy array of shape {np.shape(archive)}, not an .npz archive")
    with archive:
        try:
            data = {k: archive[k] for k in archive.files}
        except _UNREADABLE as e:          # a member cut short or altered (bad CRC), or of objects
            raise ValueError(f"{what}: it is damaged, its arrays cannot be read "
                             f"({type(e).__name__}: {e})") from None
    if "config" not in data:
        names = ", ".join(sorted(data)[:8]) + (", ..." if len(data) > 8 else "")
        raise ValueError(f"{what}: it has no 'config' entry (its entries: {names or 'none'})")
    try:
        config = json.loads(str(data.pop("config")))
    except json.JSONDecodeError as e:
        raise ValueError(f"{what}: its 'config' entry is not JSON ({e})") from None
    found = config.get("format") if isinstance(config, dict) else None
    if found != FORMAT:
        raise ValueError(f"{what}: its 'config' names the format {found!r}")
    del config["format"]
    return config, data
