"""Headless rendering of drum scenes to images.

``make_renderer("auto")`` gives the GGUI renderer (Vulkan, offscreen) where
Vulkan works and the software renderer (Taichi kernels) elsewhere; each
renderer's ``name`` says which one is in use. Both take the same
:class:`DrumCamera` and return (H, W, 3) uint8 images, row 0 at the top.
"""
from .camera import Camera, DrumCamera
from .colors import COLORINGS, grain_colors
from .factory import RENDERERS, make_renderer

__all__ = ["COLORINGS", "Camera", "DrumCamera", "RENDERERS", "grain_colors", "make_renderer"]
