"""Software renderer: sphere splatting in Taichi kernels, for machines without Vulkan.

Each grain is projected with the camera's pinhole model and drawn as a disc
of its projected radius; a depth buffer (the f32 depth's bit pattern, which
orders like the depth for positive values, under an atomic min) keeps the
nearest sphere surface per pixel, shaded with an ambient plus a Lambert term.
The drum outline is drawn as anti-aliased-free 2-pixel lines on top.
"""

import math

import numpy as np
import taichi as ti

from .camera import DrumCamera, rim_points


@ti.data_oriented
class SoftwareRenderer:
    name = "software (taichi kernels)"

    def __init__(self, camera: DrumCamera, n_grains: int, origin=(0.0, 0.0, 0.0),
                 background=(1.0, 1.0, 1.0)):
        self.camera = camera
        self.origin = np.asarray(origin, float)
        self.background = np.asarray(background, np.float32)
        n = max(n_grains, 1)
        self.n = n
        w, h = camera.width, camera.height
        self.screen = ti.Vector.field(3, ti.f32, shape=n)     # pixel x, pixel y, depth [m]
        self.pixel_radius = ti.field(ti.f32, shape=n)
        self.colours = ti.Vector.field(3, ti.f32, shape=n)
        self.depth = ti.field(ti.i32, shape=(h, w))
        self.image = ti.Vector.field(3, ti.f32, shape=(h, w))

    @ti.kernel
    def _clear(self, bg: ti.types.vector(3, ti.f32)):
        for y, x in self.depth:
            self.depth[y, x] = 0x7F7FFFFF          # bits of the largest f32
            self.image[y, x] = bg

    @ti.kernel
    def _splat(self, count: ti.i32, shade: ti.template()):
        for p in range(count):
            c = self.screen[p]
            rp = self.pixel_radius[p]
            if c[2] > 0 and rp > 0.3:
                x0 = ti.max(ti.cast(ti.floor(c[0] - rp), ti.i32), 0)
                x1 = ti.min(ti.cast(ti.ceil(c[0] + rp), ti.i32), self.image.shape[1] - 1)
                y0 = ti.max(ti.cast(ti.floor(c[1] - rp), ti.i32), 0)
                y1 = ti.min(ti.cast(ti.ceil(c[1] + rp), ti.i32), self.image.shape[0] - 1)
                for y, x in ti.ndrange((y0, y1 + 1), (x0, x1 + 1)):
                    dx = (x + 0.5 - c[0]) / rp
                    dy = (y + 0.5 - c[1]) / rp
                    q = dx * dx + dy * dy
                    if q < 1.0:
                        nz = ti.sqrt(1.0 - q)
                        z = c[2] * (1.0 - 1e-4 * nz)          # nearer at the disc centre
                        key = ti.bit_cast(z, ti.i32)
                        if ti.static(not shade):
                            ti.atomic_min(self.depth[y, x], key)
                        elif self.depth[y, x] == key:
                            # light from the upper left, in front of the screen
                            light = ti.Vector([-0.45, 0.55, 0.7]).normalized()
                            lambert = ti.max(ti.Vector([dx, -dy, nz]).dot(light), 0.0)
                            self.image[y, x] = self.colours[p] * (0.35 + 0.65 * lambert)

    def _project(self, points):
        return self.camera.project(points)

    def render(self, position, radius, colors, drum=None, drum_angle=0.0, lines=None) -> np.ndarray:
        """Image (H, W, 3) uint8 of the grains (and the drum outline, and ``lines``: segments
        (M, 2, 3) [m], e.g. a mesh wall's edges)."""
        n = len(position)
        if n > self.n:
            raise ValueError(f"the renderer was made for {self.n} grains, got {n}")
        proj = self._project(position)
        screen = np.zeros((self.n, 3), np.float32)
        screen[:n] = proj
        pr = np.zeros(self.n, np.float32)
        pr[:n] = np.asarray(radius) * self.camera.pixels_per_metre(proj[:, 2])
        col = np.zeros((self.n, 3), np.float32)
        col[:n] = colors
        self.screen.from_numpy(screen)
        self.pixel_radius.from_numpy(pr)
        self.colours.from_numpy(col)
        self._clear(ti.Vector(self.background.tolist()))
        self._splat(n, False)
        self._splat(n, True)
        img = (np.clip(self.image.to_numpy(), 0, 1) * 255 + 0.5).astype(np.uint8)
        segments = []
        if drum is not None:
            circle, ticks = rim_points(drum, drum_angle)
            segments += list(zip(circle[:-1], circle[1:])) + [tuple(t) for t in ticks]
        if lines is not None:
            segments += [tuple(seg) for seg in np.asarray(lines)]
        self._draw_segments(img, segments)
        return img

    def _draw_segments(self, img, segments):
        h, w = img.shape[:2]
        for a, b in segments:
            pa, pb = self._project(np.stack([a, b]))[:, :2]
            steps = int(math.ceil(np.abs(pb - pa).max())) + 1
            pts = pa + np.linspace(0, 1, steps)[:, None] * (pb - pa)
            for ox in (0, 1):
                for oy in (0, 1):
                    x = np.clip((pts[:, 0] + ox - 0.5).astype(int), 0, w - 1)
                    y = np.clip((pts[:, 1] + oy - 0.5).astype(int), 0, h - 1)
                    img[y, x] = (51, 51, 51)
