"""Pick a renderer: GGUI where Vulkan works, else the software one."""
from __future__ import annotations

from . import ggui
from .software import SoftwareRenderer

RENDERERS = ("auto", "ggui", "software")


def make_renderer(kind: str, camera, n_grains: int, origin=(0.0, 0.0, 0.0)):
    """A renderer of ``kind`` (``"auto"``: GGUI if available, else software)."""
    if kind not in RENDERERS:
        raise ValueError(f"renderer must be one of {RENDERERS}, got {kind!r}")
    if kind == "ggui" or (kind == "auto" and ggui.available()):
        return ggui.GGUIRenderer(camera, n_grains, origin=origin)
    return SoftwareRenderer(camera, n_grains, origin=origin)
