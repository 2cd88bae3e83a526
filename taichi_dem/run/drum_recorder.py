"""Per-frame output of a drum run: the scene recorder's files, with the drum's flow numbers.

Layout under ``out_dir`` as :class:`taichi_dem.run.recorder.Recorder`'s, with ``flow.csv``
(one row a frame: the drum's turns, the dynamic angle of repose by three methods, the
Froude number, energy and speed) for its CSV, ``drum.mp4`` and ``drum.gif``, and at
the end ``angle_of_repose.png`` and ``angles.csv`` (the angle by each method over the
second half of the frames, with its standard error from block averages; see
:func:`DrumRecorder.angles`).

Each frame carries (``annotate=True``) the simulated time ``sim.time`` (the
``time_s`` of flow.csv: it counts from the start of the simulation, settling
included), the drum speed in rpm and the key to the grain colours.
"""
from __future__ import annotations

import os

import numpy as np

from ..analysis import flow
from ..analysis.flow import angle_of_repose, froude_number
from ..io.atomic import atomic_path, write_text
from .recorder import Recorder, motion_numbers
from ..walls.plane_and_drum import Drum

CSV_COLUMNS = ("frame", "time_s", "drum_turns", "angle_of_repose_deg", "surface_angle_deg",
               "principal_angle_deg", "froude", "kinetic_energy_J", "mean_speed_m_s")
ANGLE_COLUMNS = ("quantity", "axial_position_m", "mean_deg", "se_deg", "n_blocks", "frames", "from_time_s")
_BLOCKS = 8     # blocks for the standard errors of angles.csv


class DrumRecorder(Recorder):
    """Writes what a drum scene shows and measures, one frame at a time.

    ``drum_index``: the drum's wall index; a mesh drum is measured (and its Froude
    number taken) as the cylinder ``container`` it lines. ``annotate``: draw the time,
    the drum speed [rpm] and the colour key onto each frame (its cost counts in
    ``render_seconds``). ``renderer=None`` measures without pictures.
    """

    csv_name = "flow.csv"

    def __init__(self, out_dir, sim, drum_index, renderer, coloring="speed", gravity=(0, 0, -9.81),
                 initial_h=None, npz=True, vtk=True, speed_scale=0.2, annotate=True, container=None):
        super().__init__(out_dir, sim, renderer, coloring, initial_h, npz, vtk, speed_scale, annotate,
                         name="drum", rpm_of=drum_index)
        self.columns = CSV_COLUMNS
        self.drum_index = drum_index
        wall = sim.walls[drum_index]
        self.drum = wall if container is None and isinstance(wall, Drum) else container
        if self.drum is None:
            raise ValueError("container: the cylinder a mesh drum lines is needed to measure it")
        self.gravity = gravity
        self.angle_rows: list = []

    def _row(self, snap) -> dict:
        omega = self.sim.drum_speed(self.drum_index)
        return {
            "drum_turns": self.sim.drum_angle(self.drum_index) / (2 * np.pi),
            "angle_of_repose_deg": angle_of_repose(snap["position"], snap["radius"], self.drum, omega,
                                                   self.gravity),
            **self._frame_angles(snap, omega),
            "froude": froude_number(self.drum, omega, float(np.linalg.norm(self.gravity))),
            **motion_numbers(self.sim, snap),        # flow.csv keeps kinetic energy and mean speed
        }

    def _snapshot_extras(self) -> dict:
        return {"drum_angle": self.sim.drum_angle(self.drum_index)}

    def status(self, row: dict) -> str:
        return f"angle {row['angle_of_repose_deg']:.1f} deg"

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

    def finish(self, fps, movie=True, plot=True) -> dict:
        """Movie, GIF, angles.csv and the angle plot; return the paths written."""
        out = super().finish(fps, movie=movie)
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
