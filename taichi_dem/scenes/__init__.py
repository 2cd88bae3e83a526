"""Scenes: each a module with a frozen options dataclass, ``build`` (the recipe), ``run`` and
``summary``. ``taichi-dem <name>`` runs one from the command line with the same options; each
steps, records and checkpoints through :mod:`taichi_dem.run.scene_runner`."""
from . import collapse, collision, drum

__all__ = ["collapse", "collision", "drum"]
