"""Per-frame output of a drum run: PNG frames, flow numbers (CSV), NPZ and VTK snapshots.

Layout under ``out_dir``: ``frames/frame_00000.png``, ``snapshots/state_00000.npz``
and ``.vtu``, ``flow.csv`` (one row a frame), and at the end ``drum.mp4``,
``drum.gif``, ``angle_of_repose.png`` and ``angles.csv`` (the angle by each
method over the second half of the frames, with its standard error from block
averages; see :func:`DrumRecorder.angles`). Every file is written atomically, so an
interrupted run keeps every finished frame and a consistent CSV.

Each frame carries (``annotate=True``, :mod:`taichi_dem.render.overlay`) the
simulated time ``sim.time`` (the ``time_s`` of flow.csv: it counts from the
start of the simulation, settling included), the drum speed in rpm and the key
to the grain colours.
"""
from __future__ import annotations

import os
import time

import numpy as np

from .analysis import flow
from .analysis.flow import angle_of_repose, froude_number
from .io.atomic import atomic_path, write_png, write_text
from .io.snapshots import save_npz, save_vtk
from .render import overlay
from .render.camera import mesh_outline, outline_edges
from .render.colors import grain_colors
from .render.movie import write_gif, write_mp4
from .walls import Drum

CSV_COLUMNS = ("frame", "time_s", "drum_turns", "angle_of_repose_deg", "surface_angle_deg",
               "principal_angle_deg", "froude", "kinetic_energy_J", "mean_speed_m_s")
ANGLE_COLUMNS = ("quantity", "axial_position_m", "mean_deg", "se_deg", "n_blocks", "frames", "from_time_s")
_BLOCKS = 8     # blocks for the standard errors of angles.csv


class DrumRecorder:
    """Writes what a drum scene shows and measures, one frame at a time.

    ``annotate``: draw the time, the drum speed [rpm] and the colour key onto
    each frame (its cost counts in ``render_seconds``); ``False`` writes the
    renderer's image as it is. ``renderer=None`` measures without pictures:
    no PNG frames and no movie.
    """

    def __init__(self, out_dir, sim, drum_index, renderer, coloring="speed", gravity=(0, 0, -9.81),
                 initial_h=None, npz=True, vtk=True, speed_scale=0.2, annotate=True, container=None):
        self.out_dir = out_dir
        self.sim = sim
        self.drum_index = drum_index
        wall = sim.walls[drum_index]
        # a mesh drum is measured and framed as the cylinder ``container`` it lines, and
        # drawn by its edges
        self.mesh = None if isinstance(wall, Drum) else wall
        self.mesh_edges = None if self.mesh is None else outline_edges(self.mesh)
        self.drum = wall if container is None else container
        self.renderer = renderer
        self.coloring = coloring
        self.gravity = gravity
        self.initial_h = initial_h
        self.npz = npz
        self.vtk = vtk
        self.speed_scale = speed_scale
        self.annotate = annotate
        self.frames: list = []          # the PNG files written
        self.frames_taken = 0           # frames measured and saved, with or without a PNG
        self.rows: list = []
        self.angle_rows: list = []
        self.render_seconds = 0.0
        self.io_seconds = 0.0
        for sub in ("frames",) * (renderer is not None) + ("snapshots",) * (npz or vtk):
            os.makedirs(os.path.join(out_dir, sub), exist_ok=True)

    def frame(self, measure=True) -> dict:
        """Render and save the current state; append a CSV row when ``measure``."""
        k = self.frames_taken
        snap = self.sim.snapshot()
        for key in ("position", "velocity", "angular_velocity"):
            if not np.all(np.isfinite(snap[key])):
                raise FloatingPointError(f"non-finite {key} at t = {self.sim.time:.6g} s: frame {k} not written")
        omega = self.sim.drum_speed(self.drum_index)
        t0 = time.perf_counter()
        image = self._image(snap, omega) if self.renderer is not None else None
        t1 = time.perf_counter()
        if image is not None:
            path = os.path.join(self.out_dir, "frames", f"frame_{k:05d}.png")
            write_png(path, image)
            self.frames.append(path)
        if self.npz:
            save_npz(os.path.join(self.out_dir, "snapshots", f"state_{k:05d}.npz"), snap,
                     time=self.sim.time, drum_angle=self.sim.drum_angle(self.drum_index))
        if self.vtk:
            save_vtk(os.path.join(self.out_dir, "snapshots", f"state_{k:05d}.vtu"), snap)
        m = self.sim.material.mass(snap["radius"])
        inertia = self.sim.material.inertia(snap["radius"])
        speed = np.linalg.norm(snap["velocity"], axis=1)
        row = {
            "frame": k,
            "time_s": self.sim.time,
            "drum_turns": self.sim.drum_angle(self.drum_index) / (2 * np.pi),
            "angle_of_repose_deg": angle_of_repose(snap["position"], snap["radius"], self.drum, omega,
                                                   self.gravity),
            **self._frame_angles(snap, omega),
            "froude": froude_number(self.drum, omega, float(np.linalg.norm(self.gravity))),
            "kinetic_energy_J": float(0.5 * np.sum(m * speed**2)
                                      + 0.5 * np.sum(inertia * np.sum(snap["angular_velocity"] ** 2, axis=1))),
            "mean_speed_m_s": float(speed.mean()),
        }
        self.frames_taken += 1
        if measure:
            self.rows.append(row)
            self._write_csv()
        self.render_seconds += t1 - t0
        self.io_seconds += time.perf_counter() - t1
        return row

    def _image(self, snap, omega):
        """The frame's picture: the renderer's image, annotated unless ``annotate`` is off."""
        colours = grain_colors(self.coloring, snap, initial_h=self.initial_h, speed_scale=self.speed_scale)
        angle = self.sim.drum_angle(self.drum_index)
        if self.mesh is None:
            image = self.renderer.render(snap["position"], snap["radius"], colours, drum=self.drum,
                                         drum_angle=angle)
        else:
            image = self.renderer.render(snap["position"], snap["radius"], colours,
                                         lines=mesh_outline(self.mesh, angle, self.mesh_edges))
        if self.annotate:
            r = snap["radius"]
            image = overlay.annotate(image, time_s=self.sim.time, drum_rpm=overlay.rpm(omega),
                                     coloring=self.coloring, speed_scale=self.speed_scale,
                                     radius_range=(float(r.min()), float(r.max())) if len(r) else None)
        return image

    def _frame_angles(self, snap, omega) -> dict:
        """This frame's free-surface (solid-fraction iso-line) and principal-axis angles [deg]."""
        acc = self._accumulator(omega, snap["radius"])
        acc.add(snap["position"], snap["radius"])
        return {"surface_angle_deg": acc.angle(), "principal_angle_deg": acc.principal_angle()}

    def _accumulator(self, omega, radius):
        return flow.SurfaceAccumulator(self.drum, self.gravity, omega, float(np.mean(radius)))

    def angles(self) -> list:
        """Rows of angles.csv: over the second half of the frames (the bed is taken as steady
        there), the free surface of the time-averaged solid fraction (``surface``, grains
        within 2 diameters of an end wall left out), its per-frame values
        (``surface_per_frame``), the principal axis of the bed's cross-section
        (``principal``), the highest-grain angle (``top_grain``), and the surface of each
        axial slice (``slice``, at ``axial_position_m``); each with the standard error of
        its mean over consecutive blocks of frames. The time average needs the frames' NPZ
        snapshots: without them only the per-frame rows are given."""
        half = self.rows[len(self.rows) // 2:]
        if len(half) < 2:
            return []
        common = {"frames": len(half), "from_time_s": half[0]["time_s"]}
        out = []
        for quantity, column in (("surface_per_frame", "surface_angle_deg"), ("principal", "principal_angle_deg"),
                                 ("top_grain", "angle_of_repose_deg")):
            b = flow.block_average([r.get(column, np.nan) for r in half], min(_BLOCKS, len(half)))
            out.append({"quantity": quantity, "axial_position_m": "", "mean_deg": b.mean, "se_deg": b.se,
                        "n_blocks": b.n_blocks, **common})
        paths = [os.path.join(self.out_dir, "snapshots", f"state_{r['frame']:05d}.npz") for r in half]
        if not all(os.path.exists(p) for p in paths):
            return out
        acc = None
        for p in paths:
            with np.load(p) as snap:
                if acc is None:
                    acc = self._accumulator(self.sim.drum_speed(self.drum_index), snap["radius"])
                acc.add(snap["position"], snap["radius"])
        b = acc.block_average(min(_BLOCKS, len(half)), "surface")
        out.insert(0, {"quantity": "surface", "axial_position_m": "", "mean_deg": acc.angle(), "se_deg": b.se,
                       "n_blocks": b.n_blocks, **common})
        z, slice_deg = acc.slice_angles()
        for zk, ak in zip(z, slice_deg):
            out.append({"quantity": "slice", "axial_position_m": float(zk), "mean_deg": float(ak), "se_deg": "",
                        "n_blocks": "", **common})
        return out

    def _write_angles(self, rows) -> str:
        path = os.path.join(self.out_dir, "angles.csv")
        lines = [",".join(ANGLE_COLUMNS)]
        for r in rows:
            lines.append(",".join(f"{r[c]:.9g}" if isinstance(r[c], float) else str(r[c]) for c in ANGLE_COLUMNS))
        write_text(path, "\n".join(lines) + "\n")
        return path

    def resume(self, frames_done: int):
        """Continue after ``frames_done`` frames: keep their CSV rows and frame files."""
        path = os.path.join(self.out_dir, "flow.csv")
        self.rows = []
        if os.path.exists(path):
            with open(path) as f:
                header = f.readline().strip().split(",")
                for line in f:
                    values = line.strip().split(",")
                    row = {c: (int(v) if c == "frame" else float(v)) for c, v in zip(header, values)}
                    if row["frame"] < frames_done:
                        self.rows.append(row)
        self.frames_taken = frames_done
        if self.renderer is not None:
            self.frames = [os.path.join(self.out_dir, "frames", f"frame_{k:05d}.png") for k in range(frames_done)]
        self._write_csv()

    def _write_csv(self):
        lines = [",".join(CSV_COLUMNS)]
        for r in self.rows:
            lines.append(",".join(f"{r.get(c, np.nan):.9g}" if isinstance(r.get(c, np.nan), float) else str(r[c])
                                  for c in CSV_COLUMNS))
        write_text(os.path.join(self.out_dir, "flow.csv"), "\n".join(lines) + "\n")

    def finish(self, fps, movie=True, plot=True) -> dict:
        """Movie, GIF and the angle plot; return the paths written."""
        out = {"csv": os.path.join(self.out_dir, "flow.csv")}
        if self.frames:
            out["frames"] = os.path.join(self.out_dir, "frames")
        if movie and self.frames:
            out["mp4"] = write_mp4(os.path.join(self.out_dir, "drum.mp4"), self.frames, fps)
            out["gif"] = write_gif(os.path.join(self.out_dir, "drum.gif"), self.frames, fps)
        angles = self.angle_rows = self.angles() if self.rows else []
        if angles:
            out["angles"] = self._write_angles(angles)
        if plot and self.rows:
            out["plot"] = self.plot_angle(os.path.join(self.out_dir, "angle_of_repose.png"), angles)
        return out

    def plot_angle(self, path, angles=()):
        """The angles by frame, and the steady means of angles.csv with their standard errors."""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        t = [r["time_s"] for r in self.rows]
        fig, ax = plt.subplots(figsize=(6.4, 3.4), dpi=100)
        for column, label in (("surface_angle_deg", "free surface (solid fraction)"),
                              ("principal_angle_deg", "principal axis"),
                              ("angle_of_repose_deg", "highest grain")):
            ax.plot(t, [r.get(column, np.nan) for r in self.rows], "o-", ms=2, lw=0.8, label=label)
        steady = next((a for a in angles if a["quantity"] == "surface"), None)
        if steady is not None and np.isfinite(steady["se_deg"]):
            lo, hi = steady["from_time_s"], t[-1]
            ax.fill_between([lo, hi], steady["mean_deg"] - steady["se_deg"], steady["mean_deg"] + steady["se_deg"],
                            color="k", alpha=0.2, lw=0)
            ax.plot([lo, hi], [steady["mean_deg"]] * 2, "k-", lw=1.2,
                    label=f"time-averaged surface {steady['mean_deg']:.1f} ± {steady['se_deg']:.1f}°")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("dynamic angle of repose [deg]")
        ax.set_title(f"Fr = {self.rows[-1]['froude']:.3g}")
        ax.legend(fontsize=7, loc="lower right")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        with atomic_path(path, ".png") as tmp:
            fig.savefig(tmp)
        plt.close(fig)
        return path
