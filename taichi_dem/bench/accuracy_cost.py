"""What accuracy costs in time: error and cost of each time step, precision and skin.

Every setting is a point of a sweep (:mod:`taichi_dem.sweep`, scene ``accuracy``:
:mod:`taichi_dem.scenes.accuracy_case`), run in a process of its own on a local Dask
cluster (2 workers x 1 Taichi thread on 2 cores), so memory stays flat however many settings
there are, and an interrupted study picks up where it stopped (``OUT/results.csv``; rerun
the same command). For dt = t_c / k (k in 5, 10, 20, 50, 100, 200), f32 and f64, and the
Verlet skin (0.2 R; 0 = rebuild every step) where it matters:

* head-on: restitution and contact time of two grains against the closed form;
* wall impact: spin and tangential velocity after a 45-degree grain-wall impact
  (partly sticking, so no closed form) against a run at t_c/400 in f64;
* packing: relative drift of the total energy (kinetic + normal springs) of an
  undamped, frictionless dense gas of 512 grains in a periodic box over 5 ms;
* drum: dynamic angle of repose (free surface of the time-averaged solid fraction) of a
  small periodic drum (R 15 mm, 8 mm, ~280 grains) at 30 rpm, averaged over 10 turns (20 s)
  after 0.3 s of rotation, sampled every 25 ms, its standard error from 10 block means (one a
  turn), for k = 5, 10, 20, 50 in f64 and 20, 50 in f32, against the reference k = 100 in f64;
  every setting starts from the same settled bed (each point settles it identically: seed 0,
  t_c/20, f64). The error is the difference from the reference, with the standard error of
  the difference; the summary says whether each is resolved (> 2 s.e.) or only bounded, for the
  free surface and for the bed's principal axis (a less noisy measure of its inclination).

Cost: wall seconds per simulated second and particle-steps per second of the steps alone
(build, compile and state reads excluded), each point on one thread. The two-grain cases'
accuracy comes from one pair, their cost from 1000 copies of it side by side in one
simulation (1000 head-on pairs; 1000 grains striking one wall), timed over the same steps
(median of 5 runs); packing: the 5 ms after the build; drum: the rotation.
Writes OUT/accuracy_cost.csv, .md and .png (OUT: renders/accuracy_study).

    taichi-dem study                # 45 settings, ~17 min here (2 cores; the t_c/100 drum alone 12)
    taichi-dem study --no-drum      # 38 settings, ~1.5 min
    taichi-dem study --quick        # 7 settings, short drum runs: 15-70 s (a smoke check)
"""
import math
import os
import time

import numpy as np

from ..io.atomic import atomic_path, write_text
from ..core.arguments import positive_int

KS = (5, 10, 20, 50, 100, 200)
PRECISIONS = ("f64", "f32")
NO_SKIN_KS = (20, 50)                         # packing rebuilt every step (skin 0), f64
DRUM_KS = {"f64": (5, 10, 20, 50), "f32": (20, 50)}
DRUM_REFERENCE_K = 100                        # f64
OUT = os.path.join("renders", "accuracy_study")
#: The options of every point: full study and --quick.
FULL = dict(repeats=5, pairs=1000, wall_reference=400.0, settle=0.15, warmup=0.3, turns=10.0)
QUICK = dict(repeats=1, pairs=1000, wall_reference=100.0, settle=0.05, warmup=0.05, turns=0.1)
QUICK_SETTINGS = dict(head_on=(10, 50), wall=(10, 50), packing=(10,), no_skin=(), drum=(5,), drum_reference=10)
CASE_NAMES = {"head_on": "head-on", "wall": "wall", "packing": "packing", "drum": "drum"}


def settings(quick: bool = False, drum: bool = True) -> list:
    """The points of the study, slowest first (the drum's reference leads: it is the longest)."""
    def point(case, k, precision="f64", skin=0.2):
        return {"case": case, "dt_fraction": float(k), "precision": precision, "skin": float(skin)}

    if quick:
        q = QUICK_SETTINGS
        drums = [point("drum", q["drum_reference"])] + [point("drum", k) for k in q["drum"]]
        rest = ([point("packing", k) for k in q["packing"]] + [point("packing", k, skin=0.0) for k in q["no_skin"]]
                + [point("wall", k) for k in q["wall"]] + [point("head_on", k) for k in q["head_on"]])
    else:
        drums = [point("drum", DRUM_REFERENCE_K)] + sorted(
            (point("drum", k, p) for p, ks in DRUM_KS.items() for k in ks), key=lambda x: -x["dt_fraction"])
        rest = ([point("packing", k, skin=0.0) for k in NO_SKIN_KS]
                + [point(case, k, p) for case in ("packing", "wall", "head_on") for p in PRECISIONS
                   for k in sorted(KS, reverse=True)])
    return (drums if drum else []) + rest


def spec(quick: bool = False, drum: bool = True) -> dict:
    """The study's sweep spec (scene ``accuracy``)."""
    return {"scene": "accuracy", "options": dict(QUICK if quick else FULL), "points": settings(quick, drum)}


def add_arguments(p):
    p.add_argument("--out", help=f"output folder: the sweep's results.csv and points/, and accuracy_cost.csv, "
                                 f".md and .png (default: {OUT}, or {OUT}_quick with --quick)")
    p.add_argument("--quick", action="store_true",
                   help="a few settings and short drum runs (a smoke check, ~1 min)")
    p.add_argument("--workers", type=positive_int,
                   help="local Dask workers, one point and one Taichi thread each (default: one per core)")
    p.add_argument("--no-drum", action="store_true", help="skip the (slowest) drum settings")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(a):
    from ..sweep import runner
    out = a.out or (OUT + "_quick" if a.quick else OUT)
    t0 = time.perf_counter()
    summary = runner.run(spec(a.quick, not a.no_drum), out, workers=a.workers, threads=1,
                         progress=not getattr(a, "quiet", False), plot=False)
    print(runner.describe(summary))
    ids = {p.id for p in summary["points"]}
    rows = table_rows([r for r in summary["rows"] if r["point"] in ids],
                      QUICK_SETTINGS["drum_reference"] if a.quick else DRUM_REFERENCE_K)
    ran = f"{len(summary['todo'])} settings run, {summary['done_before']} done before"
    write_outputs(rows, summary["out"], failed=[r for r in summary["rows"] if r["point"] in ids and
                                                r["status"] != "done"], seconds=time.perf_counter() - t0, ran=ran)
    return rows


def _skin(r) -> str:
    if r["case"] in ("head_on", "wall"):
        return "-"
    return "0" if r["skin"] == 0 else f"{r['skin']:g}R"


def table_rows(results: list, reference_k: float = DRUM_REFERENCE_K) -> list:
    """The study's table from the sweep's rows (those done): today's columns, the drum's
    error the difference from its reference setting (k = ``reference_k``, f64)."""
    done = [r for r in results if r["status"] == "done"]
    order = {c: i for i, c in enumerate(CASE_NAMES)}
    done.sort(key=lambda r: (order[r["case"]], r["case"] == "drum" and r["dt_fraction"] == reference_k
                             and r["precision"] == "f64", r["skin"] == 0, PRECISIONS.index(r["precision"]),
                             r["dt_fraction"]))
    ref = next((r for r in done if r["case"] == "drum" and r["dt_fraction"] == reference_k
                and r["precision"] == "f64" and r["skin"] == 0.2), None)
    rows = []
    for r in done:
        row = dict(case=CASE_NAMES[r["case"]], k=int(r["dt_fraction"]), precision=r["precision"], skin=_skin(r),
                   error=_float(r["accuracy_error"]), uncertainty=_float(r["uncertainty"]), detail=r["detail"],
                   wall_per_sim_s=_float(r["wall_per_sim_s"]), grain_steps_per_s=_float(r["grain_steps_per_s"]),
                   grains=int(r["grains"]), steps_timed=int(r["steps_timed"]), angle_deg=_float(r["angle_deg"]),
                   angle_se_deg=_float(r["angle_se_deg"]), verdict="", principal_deg=_float(r.get("principal_deg")),
                   principal_se_deg=_float(r.get("principal_se_deg")), principal_verdict="", point=r["point"])
        if r["case"] == "drum":
            a, se = row["angle_deg"], row["angle_se_deg"]
            if r is ref:
                row.update(error=0.0, detail=f"reference {a:.2f} +- {se:.2f} deg", verdict="reference",
                           principal_verdict="reference")
            elif ref is None or not math.isfinite(a):
                row.update(error=math.inf if not math.isfinite(a) else math.nan,
                           detail=f"angle {a:.2f} +- {se:.2f} deg (no reference)" if ref is None else r["detail"])
            else:
                diff = a - ref["angle_deg"]
                noise = math.hypot(se, ref["angle_se_deg"])          # standard error of the difference
                row.update(error=abs(diff), uncertainty=noise, verdict=verdict(diff, noise),
                           detail=f"angle {a:.2f} +- {se:.2f} vs {ref['angle_deg']:.2f} +- "
                                  f"{ref['angle_se_deg']:.2f} deg")
                p_diff = row["principal_deg"] - _float(ref.get("principal_deg"))
                p_noise = math.hypot(row["principal_se_deg"], _float(ref.get("principal_se_deg")))
                if math.isfinite(p_diff) and math.isfinite(p_noise):
                    row["principal_verdict"] = verdict(p_diff, p_noise)
        rows.append(row)
    return rows


def verdict(diff: float, se: float) -> str:
    """Whether a difference is resolved (beyond 2 standard errors) or only bounded."""
    if abs(diff) > 2 * se:
        return f"resolved: {diff:+.2f} +- {se:.2f} deg"
    return f"bounded: |diff| < {abs(diff) + 2 * se:.2f} deg ({diff:+.2f} +- {se:.2f})"


def _float(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


COLUMNS = ("case", "k", "precision", "skin", "error", "uncertainty", "detail", "wall_per_sim_s",
           "grain_steps_per_s", "grains", "steps_timed", "angle_deg", "angle_se_deg", "verdict", "principal_deg",
           "principal_se_deg", "principal_verdict", "point")


def _csv_field(v) -> str:
    text = f"{v:.6g}" if isinstance(v, float) else str(v)
    return f'"{text}"' if "," in text else text


def write_outputs(rows, out, failed=(), seconds=None, ran=""):
    os.makedirs(out, exist_ok=True)
    write_text(os.path.join(out, "accuracy_cost.csv"),
               "\n".join([",".join(COLUMNS)] + [",".join(_csv_field(r[c]) for c in COLUMNS) for r in rows]) + "\n")
    md = ["| case | dt | precision | skin | error | +- (1 s.e.) | what | wall s / simulated s | particle-steps/s |"
          " steps timed |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        noise = f"{r['uncertainty']:.2g}" if math.isfinite(r["uncertainty"]) else "-"
        md.append(f"| {r['case']} | t_c/{r['k']} | {r['precision']} | {r['skin']} | {r['error']:.2e} | {noise} | "
                  f"{r['detail']} | {r['wall_per_sim_s']:.3g} | {r['grain_steps_per_s']:.3g} | {r['steps_timed']} |")
    if any(r["case"] in ("head-on", "wall") for r in rows):
        md += ["", "Cost is step time after the build, no state read between steps. The two-grain cases' "
               "error is of one pair; their cost of 1000 head-on pairs (2000 grains) or 1000 grains striking "
               "one wall, side by side in one simulation, over the same steps."]
    drums = [r for r in rows if r["case"] == "drum" and r["verdict"]]
    if drums:
        md += ["", "Drum angle against the reference (differences with 1 s.e.; resolved: beyond 2 s.e.):", ""]
        md += [f"* t_c/{r['k']} {r['precision']}: {r['angle_deg']:.2f} +- {r['angle_se_deg']:.2f} deg, {r['verdict']}"
               for r in drums]
        if any(r["principal_verdict"] for r in drums):
            md += ["", "The bed's principal axis (a second measure of its inclination, less noisy):", ""]
            md += [f"* t_c/{r['k']} {r['precision']}: {r['principal_deg']:.2f} +- {r['principal_se_deg']:.2f} deg"
                   + (f", {r['principal_verdict']}" if r["principal_verdict"] else "") for r in drums]
    if failed:
        md += ["", "Failed settings:", ""] + [f"* {r['point']} {r.get('case')} k={r.get('dt_fraction')} "
                                              f"{r.get('precision')}: {r['error']}" for r in failed]
    if seconds is not None:
        md += ["", f"The last run of the study: {seconds / 60:.1f} min wall time ({ran})." if ran else
               f"The last run of the study: {seconds / 60:.1f} min wall time."]
    write_text(os.path.join(out, "accuracy_cost.md"), "\n".join(md) + "\n")
    plot(rows, os.path.join(out, "accuracy_cost.png"))
    print(f"wrote {out}/accuracy_cost.csv, .md, .png")


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    cases = [c for c in CASE_NAMES.values() if any(r["case"] == c for r in rows)]
    fig, axes = plt.subplots(1, max(1, len(cases)), figsize=(4.2 * max(1, len(cases)), 3.6), dpi=100)
    units = {"head-on": "relative error", "wall": "relative error", "packing": "relative energy drift",
             "drum": "angle difference [deg]"}
    titles = {"head-on": "head-on (cost: 1000 pairs)", "wall": "wall (cost: 1000 grains)",
              "packing": "packing (512 grains)", "drum": "drum (~280 grains, 10 turns)"}
    for ax, case in zip(np.atleast_1d(axes), cases):
        for r in rows:
            if r["case"] != case or not (math.isfinite(r["error"]) and r["error"] > 0
                                         and math.isfinite(r["wall_per_sim_s"])):
                continue
            marker = {"f64": "o", "f32": "s"}[r["precision"]] if r["skin"] != "0" else "^"
            color = {"f64": "C0", "f32": "C1"}[r["precision"]] if r["skin"] != "0" else "C2"
            err = max(r["error"], 1e-12)
            ax.loglog(r["wall_per_sim_s"], err, marker, color=color, ms=5)
            if math.isfinite(r["uncertainty"]):                 # the drum's noise: 2 standard errors
                ax.errorbar(r["wall_per_sim_s"], err, yerr=[[min(2 * r["uncertainty"], 0.95 * err)],
                                                            [2 * r["uncertainty"]]], color=color, lw=0.8)
            ax.annotate(f"/{r['k']}", (r["wall_per_sim_s"], err), fontsize=7, xytext=(3, 2),
                        textcoords="offset points")
        ax.set_title(titles[case], fontsize=10)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("cost [wall s per simulated s]")
        ax.set_ylabel(units[case])
        ax.grid(alpha=0.3, which="both")
    handles = [plt.Line2D([], [], ls="", marker="o", color="C0", label="f64"),
               plt.Line2D([], [], ls="", marker="s", color="C1", label="f32"),
               plt.Line2D([], [], ls="", marker="^", color="C2", label="f64, skin 0")]
    np.atleast_1d(axes)[0].legend(handles=handles, fontsize=8)
    fig.tight_layout()
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp)
    plt.close(fig)
