"""Per-frame output of any scene: PNG frames, a row of numbers (CSV), NPZ and VTK snapshots.

Layout under ``out_dir``: ``frames/frame_00000.png``, ``snapshots/state_00000.npz``
and ``.vtu``, ``measures.csv`` (one row a frame: time, kinetic energy, speeds,
touching pairs, and the scene's own ``measures``), and at the end ``NAME.mp4`` and
``NAME.gif``. Every file is written atomically, so an interrupted run keeps every
finished frame and a consistent CSV, and :meth:`Recorder.resume` continues them.

Each frame shows the grains and the walls with an extent: a drum by its rim and
spokes (they turn with it), a mesh wall by its outline edges (turned with it).
``annotate=True`` draws the simulated time, a drum's speed (``rpm_of``) and the colour key on it
(:mod:`taichi_dem.render.overlay`).
"""
from __future__ import annotations

import os
import time

import numpy as np

from ..io.atomic import write_png, write_text
from ..io.snapshots import save_npz, save_vtk
from ..walls.mesh_wall import MeshWall
from ..render import overlay
from ..render.camera import mesh_outline, outline_edges
from ..render.colors import grain_colors
from ..render.movie import write_gif, write_mp4
from ..walls.plane_and_drum import Drum

BASE_COLUMNS = ("frame", "time_s", "kinetic_energy_J", "mean_speed_m_s", "max_speed_m_s", "touching_pairs")


def motion_numbers(sim, snap) -> dict:
    """Kinetic energy (translation and rotation) [J], mean and largest grain speed [m/s]."""
    m = sim.material.mass(snap["radius"])
    inertia = sim.material.inertia(snap["radius"])
    speed = np.linalg.norm(snap["velocity"], axis=1)
    return {"kinetic_energy_J": float(0.5 * np.sum(m * speed**2)
                                      + 0.5 * np.sum(inertia * np.sum(snap["angular_velocity"] ** 2, axis=1))),
            "mean_speed_m_s": float(speed.mean()) if len(speed) else 0.0,
            "max_speed_m_s": float(speed.max()) if len(speed) else 0.0}


class Recorder:
    """Writes what a scene shows and measures, one frame at a time.

    ``renderer=None`` measures without pictures: no PNG frames and no movie.
    ``measures``: ``{column: f(snapshot, sim) -> number}``, the scene's own numbers, added
    to each CSV row after the standard columns. ``name``: the movie's file name.
    ``initial_h``: each grain's starting horizontal position relative to the middle, for
    ``coloring="initial"``. ``rpm_of``: the index of a drum (or mesh) wall whose speed the
    annotation shows (``None``: none). ``lines``: fixed segments (M, 2, 3) [m] drawn on every
    frame, e.g. where a floor plane meets the picture.
    """

    csv_name = "measures.csv"

    def __init__(self, out_dir, sim, renderer=None, coloring="speed", initial_h=None, npz=True, vtk=True,
                 speed_scale=0.2, annotate=True, measures=None, name="scene", rpm_of=None, lines=None):
        self.out_dir = out_dir
        self.sim = sim
        self.renderer = renderer
        self.coloring = coloring
        self.initial_h = initial_h
        self.npz = npz
        self.vtk = vtk
        self.speed_scale = speed_scale
        self.annotate = annotate
        self.measures = dict(measures or {})
        for column in self.measures:
            if column in BASE_COLUMNS:
                raise ValueError(f"measures: {column!r} is a standard column ({', '.join(BASE_COLUMNS)})")
        self.columns = BASE_COLUMNS + tuple(self.measures)
        self.name = name
        self.rpm_of = rpm_of
        self.lines = None if lines is None else np.asarray(lines, float).reshape(-1, 2, 3)
        self.frames: list = []          # the PNG files written
        self.frames_taken = 0           # frames measured and saved, with or without a PNG
        self.rows: list = []
        self.render_seconds = 0.0
        self.io_seconds = 0.0
        self._edges = {}                # mesh wall index -> its outline edges
        for sub in ("frames",) * (renderer is not None) + ("snapshots",) * (npz or vtk):
            os.makedirs(os.path.join(out_dir, sub), exist_ok=True)

    # -------------------------------------------------------------- one frame
    def frame(self) -> dict:
        """Render and save the current state; append its CSV row and return it."""
        k = self.frames_taken
        snap = self.sim.snapshot()
        for key in ("position", "velocity", "angular_velocity"):
            if not np.all(np.isfinite(snap[key])):
                raise FloatingPointError(f"non-finite {key} at t = {self.sim.time:.6g} s: frame {k} not written")
        t0 = time.perf_counter()
        image = self._image(snap) if self.renderer is not None else None
        t1 = time.perf_counter()
        if image is not None:
            path = os.path.join(self.out_dir, "frames", f"frame_{k:05d}.png")
            write_png(path, image)
            self.frames.append(path)
        if self.npz:
            save_npz(os.path.join(self.out_dir, "snapshots", f"state_{k:05d}.npz"), snap, time=self.sim.time,
                     **self._snapshot_extras())
        if self.vtk:
            save_vtk(os.path.join(self.out_dir, "snapshots", f"state_{k:05d}.vtu"), snap)
        row = {"frame": k, "time_s": self.sim.time, **self._row(snap)}
        self.frames_taken += 1
        self.rows.append(row)
        self._write_csv()
        self.render_seconds += t1 - t0
        self.io_seconds += time.perf_counter() - t1
        return row

    def _row(self, snap) -> dict:
        """The frame's numbers after ``frame`` and ``time_s``."""
        row = {**motion_numbers(self.sim, snap), "touching_pairs": self.sim.touching_pairs()}
        row.update({column: float(f(snap, self.sim)) for column, f in self.measures.items()})
        return row

    def _snapshot_extras(self) -> dict:
        """Scalars stored beside the state in each NPZ snapshot: every turning wall's angle [rad]."""
        return {f"wall_{k}_angle": self.sim.drum_angle(k) for k in self.sim.drums.speeds}

    def _image(self, snap):
        """The frame's picture: grains, the walls with an extent, and the annotation."""
        colours = grain_colors(self.coloring, snap, initial_h=self.initial_h, speed_scale=self.speed_scale)
        drum, drum_angle, lines = self._wall_drawing()
        extra = {} if lines is None else {"lines": lines}
        image = self.renderer.render(snap["position"], snap["radius"], colours, drum=drum, drum_angle=drum_angle,
                                     **extra)
        if self.annotate:
            r = snap["radius"]
            omega = None if self.rpm_of is None else self.sim.drum_speed(self.rpm_of)
            image = overlay.annotate(image, time_s=self.sim.time,
                                     drum_rpm=None if omega is None else overlay.rpm(omega),
                                     coloring=self.coloring, speed_scale=self.speed_scale,
                                     radius_range=(float(r.min()), float(r.max())) if len(r) else None)
        return image

    def _wall_drawing(self):
        """(drum, its angle, segments) to draw: the first analytic drum by its rim, every mesh
        wall by its outline edges, turned as far as it has turned, and the fixed ``lines``."""
        drum, drum_angle, lines = None, 0.0, [] if self.lines is None else [self.lines]
        for k, wall in enumerate(self.sim.walls):
            if isinstance(wall, MeshWall):
                if k not in self._edges:
                    self._edges[k] = outline_edges(wall)
                lines.append(mesh_outline(wall, self.sim.drum_angle(k), self._edges[k]))
            elif isinstance(wall, Drum) and drum is None:
                drum, drum_angle = wall, self.sim.drum_angle(k)
        return drum, drum_angle, (np.concatenate(lines) if lines else None)

    # -------------------------------------------------------------- the run's files
    def resume(self, frames_done: int):
        """Continue after ``frames_done`` frames: keep their CSV rows and frame files."""
        path = os.path.join(self.out_dir, self.csv_name)
        self.rows = []
        if os.path.exists(path):
            with open(path) as f:
                header = f.readline().strip().split(",")
                for line in f:
                    values = line.strip().split(",")
                    row = {c: (int(v) if c in ("frame", "touching_pairs") else float(v))
                           for c, v in zip(header, values)}
                    if row["frame"] < frames_done:
                        self.rows.append(row)
        self.frames_taken = frames_done
        if self.renderer is not None:
            self.frames = [os.path.join(self.out_dir, "frames", f"frame_{k:05d}.png") for k in range(frames_done)]
        self._write_csv()

    def _write_csv(self):
        lines = [",".join(self.columns)]
        for r in self.rows:
            lines.append(",".join(f"{r.get(c, np.nan):.9g}" if isinstance(r.get(c, np.nan), float) else str(r[c])
                                  for c in self.columns))
        write_text(os.path.join(self.out_dir, self.csv_name), "\n".join(lines) + "\n")

    def status(self, row: dict) -> str:
        """A few words on the latest frame for the progress bar."""
        return ""

    def finish(self, fps, movie=True) -> dict:
        """The movie and GIF of the frames at ``fps``; return the paths written."""
        out = {"csv": os.path.join(self.out_dir, self.csv_name)}
        if self.frames:
            out["frames"] = os.path.join(self.out_dir, "frames")
        if movie and self.frames:
            out["mp4"] = write_mp4(os.path.join(self.out_dir, f"{self.name}.mp4"), self.frames, fps)
            out["gif"] = write_gif(os.path.join(self.out_dir, f"{self.name}.gif"), self.frames, fps)
        return out
