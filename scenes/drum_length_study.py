"""What sets the default drum's angle: its end walls and its length, and when the bed is steady.

    python scenes/drum_length_study.py            # -> renders/drum_length_study/ (about 25 min on 2 cores)

Runs the default drum (30 rpm, fill 0.33, Table 1, end walls turning with the shell) as it
is, with frictionless end walls, 20 and 40 mm long, and with a periodic axis instead of end
walls; 20 snapshots a second. Prints, and writes to ``table.md``: each run's steady angles
(angles.csv: over the second half of the rotation, +- the standard error of 8 block means)
and the free surface of the time-averaged bed in each 1 s window of rotation, which shows
when the bed is steady. docs/drum.md quotes these tables.
"""
import dataclasses
import os
import time

import numpy as np

from taichi_dem.analysis.surface import SurfaceAccumulator
from taichi_dem.scenes import drum

OUT = os.path.join("renders", "drum_length_study")
BASE = drum.DrumOptions(fps=20.0, movie=False, frames=False, quiet=True)
RUNS = (   # label, options changed from BASE
    ("10 mm, end walls", dict(duration=8.0)),
    ("10 mm, frictionless end walls (`--end-wall-mu 0`)", dict(duration=5.0, end_wall_mu=0.0)),
    ("20 mm, end walls (`--length 0.02`)", dict(duration=4.0, length=0.02)),
    ("40 mm, end walls (`--length 0.04`)", dict(duration=3.0, length=0.04)),
    ("10 mm, periodic axis (`--periodic`, no end walls)", dict(duration=8.0, periodic=True)),
)


def windows(o: drum.DrumOptions, result: dict, seconds: float = 1.0) -> list:
    """The free-surface angle [deg] of the time-averaged bed in each window of ``seconds`` of
    rotation, from the run's NPZ snapshots."""
    rows = result["rows"]
    start = rows[0]["time_s"]
    out = []
    for k in range(int(round((rows[-1]["time_s"] - start) / seconds))):
        lo, hi = start + k * seconds, start + (k + 1) * seconds
        acc = None
        for r in rows:
            if lo <= r["time_s"] < hi:
                with np.load(os.path.join(o.out, "snapshots", f"state_{r['frame']:05d}.npz")) as snap:
                    if acc is None:
                        acc = SurfaceAccumulator(drum.container(o), drum.GRAVITY, o.angular_velocity,
                                                 float(np.mean(snap["radius"])))
                    acc.add(snap["position"], snap["radius"])
        out.append(acc.angle() if acc is not None else float("nan"))
    return out


def main():
    table = ["| drum | grains | rotation | free surface | principal axis | highest grain | axial slices (end ... end) "
             "| 1 s windows of rotation (free surface) | wall time |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, change in RUNS:
        o = dataclasses.replace(BASE, out=os.path.join(OUT, label.split(" (")[0].replace(", ", "_").replace(" ", "_")),
                                **change)
        t0 = time.perf_counter()
        r = drum.run(o)
        rows = {a["quantity"]: a for a in r["angle_rows"] if a["quantity"] != "slice"}
        slices = ", ".join(f"{a['mean_deg']:.1f}" for a in r["angle_rows"] if a["quantity"] == "slice")
        cell = [f"{rows[q]['mean_deg']:.1f} ± {rows[q]['se_deg']:.1f}°" for q in ("surface", "principal", "top_grain")]
        table.append(f"| {label} | {r['grains']} | {o.duration:g} s | **{cell[0]}** | {cell[1]} | {cell[2]} | {slices}° "
                     f"| {', '.join(f'{a:.1f}' for a in windows(o, r))}° | {(time.perf_counter() - t0) / 60:.1f} min |")
        print(table[-1], flush=True)
    text = "\n".join(table) + "\n"
    with open(os.path.join(OUT, "table.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
