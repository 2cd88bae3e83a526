"""The accuracy-cost study's settings as a sweep scene: one case at one dt, precision and skin.

    from taichi_dem.bench import accuracy_cases as ac
    r = ac.run(ac.AccuracyOptions(case="head_on", dt_fraction=50))   # or a sweep point: scene "accuracy"

Cases (``dt = t_c / dt_fraction``):

* ``head_on``: restitution and contact time of two grains against the closed forms
  (:func:`taichi_dem.analysis.collision.head_on`, one pair, the state read every step);
* ``wall``: spin and tangential velocity after a 45-degree grain-wall impact (partly
  sticking, so no closed form) against the same impact at t_c/400 in f64;
* ``packing``: relative drift of the total energy (kinetic + normal springs) of an
  undamped, frictionless dense gas of 512 grains in a periodic box over 5 ms;
* ``drum``: dynamic angle of repose of a small periodic drum (R 15 mm, 8 mm, ~280 grains)
  at 30 rpm: the free surface of the time-averaged solid fraction
  (:class:`taichi_dem.analysis.surface.SurfaceAccumulator`), sampled every 25 ms over
  ``turns`` turns after ``warmup`` s of rotation, with its standard error from ``blocks``
  block means. Every setting starts from the same settled bed: each point fills and settles
  it the same way (seed 0, t_c/20, f64, 0.15 s with strong damping), which is deterministic
  on the CPU; ``start_checksum`` (a hash of the settled positions) shows it.

Cost is step time after the build (fields, lists and kernels excluded), with no state read
between the timed ``step(n)`` calls. The two-grain cases' accuracy comes from the single
pair, but their cost from ``pairs`` copies of it in one simulation (head-on: 1000 pairs side
by side, 3 R apart, so they never meet; wall: 1000 grains striking one plane side by side),
timed over the same steps as the single pair (median of ``repeats`` fresh runs); the cost
run's restitution and its largest deviation from the single pair are recorded, so it is seen
to be the same physics. Packing: the 5 ms timed after the build (no re-sort within them). Drum: the rotation's steps.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import time

import numpy as np

from ..model import timestep
from ..analysis.collision import head_on, head_on_start, wall_impact, wall_restitution
from ..analysis.surface import SurfaceAccumulator
from ..core.backend import ensure_initialized
from .fill import fill_drum, grains_for_fill, radii
from ..model.material import Effects, Material
from .options import check_choices, finite_positive, option, require
from ..engine.simulation import NonFiniteStateError, Simulation
from ..walls.plane_and_drum import Drum, PlaneWall

CASES = ("head_on", "wall", "packing", "drum")
IMPACT_ANGLE_DEG = 45.0
PACKING_GRAINS = 8        # per side of the packing's lattice (512 grains)
DRUM_FILL = 0.35
DRUM_SETTLE_K = 20.0      # the shared start settles at t_c / 20 in f64


@dataclasses.dataclass(frozen=True)
class AccuracyOptions:
    """One setting of the accuracy-cost study."""
    case: str = option("head_on", "which measurement", CASES)
    dt_fraction: float = option(20.0, "time step dt = t_c / dt_fraction, > 0")
    precision: str = option("f64", "floating-point precision of the state", ("f32", "f64"))
    skin: float = option(0.2, "Verlet skin [grain radii] of the packing and the drum; 0: rebuild every step")
    speed: float = option(0.2, "impact speed of the two-grain cases [m/s], > 0")
    pairs: int = option(1000, "head-on pairs (wall: grains) of the two-grain cases' cost run, >= 1")
    repeats: int = option(5, "cost runs of the two-grain cases (the median is reported), >= 1")
    wall_reference: float = option(400.0, "the wall case's reference dt = t_c / wall_reference (f64), > 0")
    packing_time: float = option(0.005, "simulated time of the packing [s], > 0")
    rpm: float = option(30.0, "drum speed [rev/min], > 0")
    warmup: float = option(0.3, "drum: rotation before the averaging [s], >= 0")
    turns: float = option(10.0, "drum: turns averaged, > 0")
    sample: float = option(0.025, "drum: angle sampled every [s], > 0")
    blocks: int = option(10, "drum: blocks whose means give the angle's standard error, >= 2")
    settle: float = option(0.15, "drum: settling of the shared start [s], > 0")
    seed: int = option(0, "drum: seed of the fill")
    out: str = option(os.path.join("renders", "accuracy_study", "point"), "output folder (unused: rows only)")

    def __post_init__(self):
        check_choices(self)
        finite_positive(self, "dt_fraction", "speed", "wall_reference", "packing_time", "rpm", "turns", "sample",
                        "settle")
        require(math.isfinite(self.skin) and self.skin >= 0, "skin", "a finite number >= 0", self.skin)
        require(math.isfinite(self.warmup) and self.warmup >= 0, "warmup", "a finite number >= 0", self.warmup)
        require(self.pairs >= 1, "pairs", ">= 1", self.pairs)
        require(self.repeats >= 1, "repeats", ">= 1", self.repeats)
        require(self.blocks >= 2, "blocks", ">= 2", self.blocks)


def run(o: AccuracyOptions | None = None, material: Material | None = None) -> dict:
    """Run one setting; return its numbers (the keys of :data:`METRICS`, those that apply)."""
    o = o or AccuracyOptions()
    ensure_initialized()
    mat = material or Material()
    return {"head_on": _head_on, "wall": _wall, "packing": _packing, "drum": _drum}[o.case](o, mat)


#: The columns :func:`metrics` gives a sweep's results.csv. ``accuracy_error``: the relative
#: error (head-on, wall), the energy drift (packing); the drum's is the study's (against its
#: reference setting), so NaN here. ``uncertainty``: one standard error where the value is
#: noisy (the drum's angle), else NaN.
METRICS = ("accuracy_error", "detail", "uncertainty", "wall_per_sim_s", "grain_steps_per_s", "grains",
           "steps_timed", "timed_s", "restitution", "restitution_closed_form", "contact_time_s",
           "contact_time_closed_form_s", "spin_rad_s", "tangential_velocity_m_s", "reference_spin_rad_s",
           "reference_tangential_velocity_m_s", "cost_run_restitution", "cost_run_deviation", "energy_drift",
           "angle_deg", "angle_se_deg", "principal_deg", "principal_se_deg", "angle_blocks", "averaged_s",
           "start_checksum")


def metrics(r: dict) -> dict:
    """The row of a run (it already is one: :func:`run` returns the metrics)."""
    return {k: r[k] for k in METRICS if k in r}


# ------------------------------------------------------------------------------- timing


def _lattice(n: int, spacing: float, axes: tuple) -> np.ndarray:
    """``n`` points of a square lattice of ``spacing`` in the plane of ``axes``, centred on 0."""
    side = int(math.ceil(math.sqrt(n)))
    j, k = np.divmod(np.arange(n), side)
    out = np.zeros((n, 3))
    out[:, axes[0]] = (j - (side - 1) / 2) * spacing
    out[:, axes[1]] = (k - (side - 1) / 2) * spacing
    return out


def _timed_steps(make, steps: int, repeats: int):
    """Median wall time [s] of ``steps - 1`` steps of a fresh ``make()`` after its first
    step (which builds it), over ``repeats`` runs; and the last simulation, stepped."""
    times = []
    sim = None
    for _ in range(repeats):
        if sim is not None:
            sim.destroy()
        sim = make()
        sim.step(1)                      # build: fields, neighbour lists, kernels
        t0 = time.perf_counter()
        sim.step(steps - 1)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), sim


def _cost(grains: int, steps: int, wall: float, dt: float) -> dict:
    """The cost columns of ``steps`` steps of ``grains`` grains that took ``wall`` s (NaN: not timed)."""
    ok = steps > 0 and math.isfinite(wall) and wall > 0
    return {"grains": grains, "steps_timed": steps, "timed_s": wall,
            "wall_per_sim_s": wall / (steps * dt) if ok else math.nan,
            "grain_steps_per_s": grains * steps / wall if ok else math.nan}


# ------------------------------------------------------------------------------- the cases


def _head_on(o: AccuracyOptions, mat: Material) -> dict:
    dt = timestep.contact_time(mat) / o.dt_fraction
    fx = Effects(limit_damping=False, gravity=None)
    res = head_on(mat, fx, speed=o.speed, dt=dt, precision=o.precision)
    e0, tc0 = timestep.restitution(mat), timestep.contact_time(mat)
    e_err, t_err = abs(res.restitution / e0 - 1), abs(res.contact_time / tc0 - 1)
    one, one_velocity = head_on_start(mat, o.speed, dt)  # the pair head_on runs
    centres = _lattice(o.pairs, 3.0 * mat.radius, (1, 2))  # side by side across x: they never meet
    position = (centres[:, None, :] + one[None]).reshape(-1, 3)
    velocity = np.tile(one_velocity, (o.pairs, 1))

    def make():
        sim = Simulation(mat, fx, dt=dt, precision=o.precision)
        sim.add_particles(position, velocity=velocity)
        return sim

    wall, sim = _timed_steps(make, res.steps, o.repeats)
    v = sim.snapshot()["velocity"]
    e_pairs = -(v[0::2, 0] - v[1::2, 0]) / o.speed
    deviation = float(np.max(np.abs(e_pairs - res.restitution)) / res.restitution)
    return {"accuracy_error": max(e_err, t_err), "detail": f"e {e_err:.1e}, t_c {t_err:.1e}",
            "uncertainty": math.nan, "restitution": res.restitution, "restitution_closed_form": e0,
            "contact_time_s": res.contact_time, "contact_time_closed_form_s": tc0,
            "cost_run_restitution": float(np.mean(e_pairs)), "cost_run_deviation": deviation,
            **_cost(2 * o.pairs, res.steps - 1, wall, dt)}            # _timed_steps times all but the first


def _wall(o: AccuracyOptions, mat: Material) -> dict:
    dt = timestep.contact_time(mat) / o.dt_fraction
    fx = Effects(rolling="sds", gravity=None)
    res = wall_impact(mat, fx, speed=o.speed, angle_deg=IMPACT_ANGLE_DEG, dt=dt, precision=o.precision)
    ref = wall_impact(mat, fx, speed=o.speed, angle_deg=IMPACT_ANGLE_DEG,
                      dt=timestep.contact_time(mat) / o.wall_reference)
    s_err = abs(res.spin / ref.spin - 1)
    v_err = abs(res.tangential_velocity / ref.tangential_velocity - 1)
    a = math.radians(IMPACT_ANGLE_DEG)
    v = o.speed * np.array([math.sin(a), 0.0, -math.cos(a)])
    r = mat.radius
    position = _lattice(o.pairs, 3.0 * r, (0, 1)) + [0.0, 0.0, r - 2.5 * dt * v[2]]   # as wall_impact's grain
    velocity = np.tile(v, (o.pairs, 1))

    def make():
        sim = Simulation(mat, fx, dt=dt, precision=o.precision)
        sim.add_wall(PlaneWall(point=(0, 0, 0), normal=(0, 0, 1)))
        sim.add_particles(position, velocity=velocity)
        return sim

    wall, sim = _timed_steps(make, res.steps, o.repeats)
    s = sim.snapshot()
    e_grains = -s["velocity"][:, 2] / v[2]
    deviation = max(float(np.max(np.abs(s["angular_velocity"][:, 1] / res.spin - 1))),
                    float(np.max(np.abs(s["velocity"][:, 0] / res.tangential_velocity - 1))),
                    float(np.max(np.abs(e_grains / res.normal_restitution - 1))))
    return {"accuracy_error": max(s_err, v_err), "detail": f"spin {s_err:.1e}, v_t {v_err:.1e}",
            "uncertainty": math.nan, "restitution": res.normal_restitution,
            "restitution_closed_form": wall_restitution(mat), "spin_rad_s": res.spin,
            "tangential_velocity_m_s": res.tangential_velocity, "reference_spin_rad_s": ref.spin,
            "reference_tangential_velocity_m_s": ref.tangential_velocity,
            "cost_run_restitution": float(np.mean(e_grains)), "cost_run_deviation": deviation,
            **_cost(o.pairs, res.steps - 1, wall, dt)}                # _timed_steps times all but the first


def packing_energy(snap, mat: Material, side: float) -> float:
    """Kinetic energy plus the normal springs' energy of a periodic packing [J]."""
    r = snap["radius"]
    d = snap["position"][:, None] - snap["position"][None]
    d -= side * np.round(d / side)
    overlap = np.clip(r[:, None] + r[None] - np.linalg.norm(d, axis=-1), 0, None)
    np.fill_diagonal(overlap, 0)
    m = mat.mass(r)
    return 0.5 * np.sum(m * np.sum(snap["velocity"] ** 2, 1)) + 0.25 * mat.k_n * np.sum(overlap**2)


def _packing(o: AccuracyOptions, mat: Material) -> dict:
    mat = dataclasses.replace(mat, gamma_n=0.0, gamma_t=0.0)
    fx = Effects(tangential=False, rolling=None, gravity=None)
    n_side, r = PACKING_GRAINS, mat.radius
    side = n_side * 2.1 * r
    rng = np.random.default_rng(0)
    g = (np.arange(n_side) + 0.5) * 2.1 * r
    n = n_side**3
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + rng.uniform(-0.04, 0.04, (n, 3)) * r
    vel = rng.normal(0, 0.3, pos.shape)
    dt = timestep.contact_time(mat) / o.dt_fraction
    steps = max(1, int(round(o.packing_time / dt)))
    # sorted into cell order at the first step, not again: the first re-sort (every 10 000 steps)
    # compiles kernels (0.1-0.5 s, set-up; a later one costs ~5 ms), which at t_c/200 fell in the window
    sim = Simulation(mat, fx, dt=dt, precision=o.precision, skin=o.skin * r,
                     periodic={a: (0.0, side) for a in "xyz"}, sort_every=max(10000, steps + 2))
    sim.add_particles(pos, velocity=vel)
    sim.step(1)                                   # build
    e0 = packing_energy(sim.snapshot(), mat, side)
    t0 = time.perf_counter()
    try:
        sim.step(steps)
    except NonFiniteStateError:
        return {"accuracy_error": math.inf, "detail": "went non-finite", "uncertainty": math.nan,
                "energy_drift": math.inf, **_cost(n, steps, math.nan, dt)}
    wall = time.perf_counter() - t0
    drift = abs(packing_energy(sim.snapshot(), mat, side) / e0 - 1)
    return {"accuracy_error": drift, "detail": f"energy drift {drift:.1e}", "uncertainty": math.nan,
            "energy_drift": drift, **_cost(n, steps, wall, dt)}


def drum_geometry() -> Drum:
    """The study's small periodic drum, at rest."""
    return Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.015, length=0.008, end_walls=False)


def drum_start(mat: Material, seed: int = 0, settle: float = 0.15) -> dict:
    """The settled bed every drum setting starts from: filled with ``seed``, settled for
    ``settle`` s at t_c/20 in f64 with strong damping, drum at rest (the same on every call)."""
    drum = drum_geometry()
    rad = radii(grains_for_fill(drum, mat.radius, DRUM_FILL), mat.radius)
    sim = Simulation(timestep.settling_material(mat), Effects(), dt=timestep.dt_fraction(mat, DRUM_SETTLE_K),
                     periodic={"y": (-drum.length / 2, drum.length / 2)})
    sim.add_wall(drum)
    sim.add_particles(fill_drum(drum, rad, seed=seed), radius=rad)
    sim.step(int(round(settle / sim.dt)))
    snap = sim.snapshot()
    sim.destroy()
    return {"position": snap["position"], "radius": snap["radius"]}


def _drum(o: AccuracyOptions, mat: Material) -> dict:
    start = drum_start(mat, o.seed, o.settle)
    checksum = "s" + hashlib.sha1(np.ascontiguousarray(start["position"]).tobytes()).hexdigest()[:12]
    drum = drum_geometry()
    omega = o.rpm * 2 * math.pi / 60
    dt = timestep.contact_time(mat) / o.dt_fraction
    sim = Simulation(mat, Effects(), dt=dt, precision=o.precision, skin=o.skin * mat.radius,
                     periodic={"y": (-drum.length / 2, drum.length / 2)})
    sim.add_wall(dataclasses.replace(drum, angular_velocity=omega))
    sim.add_particles(start["position"], radius=start["radius"])
    sim.step(1)                                   # build
    per = max(1, int(round(o.sample / dt)))
    warmup = int(round(o.warmup / (per * dt)))
    samples = int(round(o.turns * 2 * math.pi / omega / (per * dt)))
    acc = SurfaceAccumulator(drum, (0.0, 0.0, -9.81), omega, mat.radius)
    grains = len(start["radius"])
    wall = 0.0
    try:
        for frame in range(warmup + samples):
            t0 = time.perf_counter()
            sim.step(per)
            wall += time.perf_counter() - t0
            if frame >= warmup:
                s = sim.snapshot()
                acc.add(s["position"], s["radius"])
    except NonFiniteStateError:
        return {"accuracy_error": math.nan, "detail": "went non-finite", "uncertainty": math.nan,
                "angle_deg": math.nan, "angle_se_deg": math.nan, "start_checksum": checksum,
                **_cost(grains, sim.steps - 1, math.nan, dt)}
    surface = acc.block_average(o.blocks, "surface")
    principal = acc.block_average(o.blocks, "principal")
    steps = (warmup + samples) * per
    return {"accuracy_error": math.nan, "detail": f"angle {surface.mean:.2f} +- {surface.se:.2f} deg",
            "uncertainty": surface.se, "angle_deg": surface.mean, "angle_se_deg": surface.se,
            "principal_deg": principal.mean, "principal_se_deg": principal.se, "angle_blocks": surface.n_blocks,
            "averaged_s": samples * per * dt, "start_checksum": checksum, **_cost(grains, steps, wall, dt)}
