"""Golden regression: the loads and histories of one step against an independent NumPy model.

A fixed, seeded cluster of 50 polydisperse grains (R = 0.8-1.2 mm) sits in the
corner of a rotating drum (shell and end wall) and a tilted plane wall: ~100
grain pairs and ~20 grain-wall contacts overlap, every velocity and spin is
random, and every contact is given a random history (3-D vectors, out of the
tangent plane, so turning them into it matters). ``reference_model.py``
computes, from that exact input and from MODEL.md alone, the force and torque on
every grain and every contact's new history; the simulator (f64) must agree to
1e-12. The comparison is repeated for three consecutive steps, each time from
the simulator's own state and histories, so the carrying of histories from step
to step is checked too, and their dropping: one grain is sent away from its only
partner so that their contact ends in the third step, and every listed pair not in
touch must hold a zero history.

How the loads are compared, and why 1e-12 means something. The simulator keeps
the loads it applied in the last step (``snapshot()["force"]``, ``["torque"]``:
the contact and wall loads, without gravity), so forces are compared directly,
not recovered from velocity changes (v changes by dt F / m ~ 5 % of v per step
here, which would cost ~1.5 digits). A grain's load is a sum of contact loads
that partly cancel, so its round-off is set by the size of the terms, not of
the sum: the error of grain i is measured as ``|F_code - F_ref| / sum_c |F_c|``
(likewise for torques, with each contact's torque terms), which is the
relative error of a sum in the only sense floating point can promise. The
tolerance 1e-12 is ~4500 ulp: the overlaps (4-20 um out of radii sums of ~2 mm,
a 100-fold cancellation) and the wall overlaps (3-8 um out of a 7 mm drum
radius, up to 2300-fold) legitimately cost up to ~2300 ulp of the overlap (the
errors seen are 2e-14 to 2e-13); any error in a formula, a sign, a coefficient
or a branch is many orders larger: every case also computes the reference with
each of its coefficients 30 % wrong and requires it to disagree by more than
1e-6 (it does by 1e-2 to 1). The plain relative error ``|dF| / |F|`` is
reported as well (``pytest -s``). Histories are compared per contact the same
way (relative to the size of the numbers they are formed from). Every branch
decision (sliding or sticking, slipping or not, clamped or not) is checked to be
at least 1e-6 away from its threshold, and every overlap at least 1e-7 of the
radii away from zero, so round-off cannot flip one.

The input histories are written into the simulator's contact pool
(``sim.pool``) and per-grain wall histories (``sim._wall_set``) after the lists
are built and before the first step; the new ones are read back from there.
The cases: normal law only (with the limit_damping clamp), tangential, rolling
"sds", rolling "viscous" with the literal eq. (1) (pulls), twisting "sds", and
walls with their own materials (the last two skip until those features exist).
"""
from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import numpy as np
import pytest

import taichi_dem as td
import reference_model as ref

TOL = 1e-12
STEPS = 3
N_GRAINS = 50
SEED = 20261214
DT = 1.0e-6
GRAVITY = (0.5, -1.0, -9.81)

# grain-grain overlaps and gaps [m]: in contact by 4-20 um, or apart by more than 4 um, so
# that nothing starts or ends within round-off (a grain moves ~0.3 um per step)
PAIR_BAND = (4.0e-6, 2.0e-5)
# grain-wall overlaps [m]: below 1 % of the radius (the start-up check refuses more)
WALL_BAND = (3.0e-6, 7.5e-6)
GAP = 4.0e-6
WALL_LAYER = 20      # the first grains placed must touch a wall

# Table 1 where it gives a mix of branches; gamma_n, gamma_t, k_r, gamma_r raised so that
# every term of every law is of the same order (the clamp happens, dashpots matter)
MATERIAL = dict(density=2.5e3, radius=1.0e-3, k_n=1.0e4, gamma_n=0.2, k_t=6.0e3, gamma_t=0.1, mu=0.5,
                eta_r=2.0e-8, k_r=1.0e-5, gamma_r=1.0e-8, mu_r=0.05)
TWIST = dict(k_tw=1.0e-5, gamma_tw=3.0e-9, mu_tw=1.0e-5)
# the walls' own materials (every coefficient different from the grains' and each other's)
WALL_MATERIAL = dict(k_n=2.0e4, gamma_n=0.15, k_t=4.0e3, gamma_t=0.05, mu=0.3, eta_r=3.0e-8,
                     k_r=2.0e-5, gamma_r=2.0e-8, mu_r=0.1, k_tw=2.0e-5, gamma_tw=1.0e-9, mu_tw=2.0e-5)
DRUM_MATERIAL = dict(k_n=1.5e4, gamma_n=0.25, k_t=8.0e3, gamma_t=0.12, mu=0.7, eta_r=1.0e-8,
                     k_r=5.0e-6, gamma_r=5.0e-9, mu_r=0.03, k_tw=5.0e-6, gamma_tw=5.0e-9, mu_tw=5.0e-6)
END_WALL_MATERIAL = dict(k_n=1.2e4, gamma_n=0.1, k_t=5.0e3, gamma_t=0.08, mu=0.4, eta_r=4.0e-8,
                         k_r=1.5e-5, gamma_r=1.5e-8, mu_r=0.07, k_tw=8.0e-6, gamma_tw=2.0e-9, mu_tw=8.0e-6)

DRUM = dict(center=(0.0, 0.0, 0.0), axis=tuple(np.array([1.0, 0.1, 0.05]) / np.linalg.norm([1.0, 0.1, 0.05])),
            radius=7.0e-3, length=24.0e-3, angular_velocity=4.0)
PLANE = dict(point=(0.0, 0.0, -4.0e-3),
             normal=tuple(np.array([0.05, 0.6, 0.8]) / np.linalg.norm([0.05, 0.6, 0.8])))


def _has_twisting() -> bool:
    return "twisting" in {f.name for f in dataclasses.fields(td.Effects)} and \
        "k_tw" in {f.name for f in dataclasses.fields(td.Material)}


def _has_wall_material() -> bool:
    return all("material" in {f.name for f in dataclasses.fields(w)} for w in (td.PlaneWall, td.Drum))


def _has_end_wall_material() -> bool:
    return "end_wall_material" in {f.name for f in dataclasses.fields(td.Drum)}


# ------------------------------------------------------------------ the scene
def _wall_coefficients(values):
    return {k: v for k, v in values.items() if _has_twisting() or not k.endswith("_tw")}


def _surfaces(wall_materials=False):
    """The reference's wall surfaces, in the simulator's slot order (planes, then per drum:
    shell, end wall at -L/2, end wall at +L/2), with the walls' own coefficients if asked."""
    plane = {"kind": "plane", **PLANE}
    drum = {k: DRUM[k] for k in ("center", "axis")} | {"omega": DRUM["angular_velocity"]}
    end = dict(drum)
    if wall_materials:
        plane["coef"] = _wall_coefficients(WALL_MATERIAL)
        drum["coef"] = end["coef"] = _wall_coefficients(DRUM_MATERIAL)
        if _has_end_wall_material():
            end["coef"] = _wall_coefficients(END_WALL_MATERIAL)
    return [plane, {"kind": "shell", "radius": DRUM["radius"], **drum},
            {"kind": "end", "side": -1, "length": DRUM["length"], **end},
            {"kind": "end", "side": +1, "length": DRUM["length"], **end}]


def _wall_deltas(surfaces, r, radius):
    out = []
    for s in surfaces:
        delta, n, _, _ = ref.wall_geometry(s, r, radius)
        out.append((delta, n))
    return out


def _admissible(delta, band):
    return delta <= -GAP or band[0] <= delta <= band[1]


def _spheres_meet(centres, dists, rng):
    """A point at the given distances from two or three centres (None if there is none)."""
    a, b = centres[0], centres[1]
    d = np.linalg.norm(b - a)
    ex = (b - a) / d
    x = (d * d + dists[0] ** 2 - dists[1] ** 2) / (2 * d)
    if len(centres) == 2:
        h2 = dists[0] ** 2 - x * x
        if h2 <= 0:
            return None
        u = np.cross(ex, rng.normal(size=3))
        u /= np.linalg.norm(u)
        v = np.cross(ex, u)
        phi = rng.uniform(0, 2 * np.pi)
        return a + x * ex + math.sqrt(h2) * (math.cos(phi) * u + math.sin(phi) * v)
    c = centres[2]
    i = np.dot(ex, c - a)
    ey = c - a - i * ex
    j = np.linalg.norm(ey)
    if j < 1e-9:
        return None
    ey /= j
    ez = np.cross(ex, ey)
    y = (dists[0] ** 2 - dists[2] ** 2 + i * i + j * j) / (2 * j) - i * x / j
    h2 = dists[0] ** 2 - x * x - y * y
    if h2 <= 0:
        return None
    return a + x * ex + y * ey + rng.choice([-1.0, 1.0]) * math.sqrt(h2) * ez


def _candidate(rng, pos, radius, k):
    """A place for grain k touching one, two or three placed grains (a random choice)."""
    j = int(rng.integers(k))
    if k == 1 or rng.uniform() < 0.1:
        u = rng.normal(size=3)
        return pos[j] + u / np.linalg.norm(u) * (radius[k] + radius[j] - rng.uniform(*PAIR_BAND))
    near = np.flatnonzero(np.linalg.norm(pos - pos[j], axis=1) < radius[j] + radius[:k] + 2.2 * radius[k])
    near = near[near != j]
    if len(near) == 0:
        return None
    m = min(len(near), int(rng.choice([1, 2])))
    chosen = [j] + list(rng.choice(near, size=m, replace=False))
    dists = [radius[k] + radius[c] - rng.uniform(*PAIR_BAND) for c in chosen]
    return _spheres_meet([pos[c] for c in chosen], dists, rng)


@functools.lru_cache(maxsize=None)
def _cluster(seed, n):
    return _grow_cluster(seed, n)


def build_cluster(seed=SEED, n=N_GRAINS):
    """The cluster (copies of the cached arrays) and the random generator that made it."""
    *arrays, state = _cluster(seed, n)
    rng = np.random.default_rng()
    rng.bit_generator.state = state
    return (*(a.copy() for a in arrays), rng)


def _grow_cluster(seed, n):
    """Grains grown one by one from the corner of shell, end wall and plane: each new grain is
    the candidate (of 40 or more) that touches the most grains and walls, with every overlap and gap
    kept in the bands above. Returns position, velocity, angular velocity (N, 3), radius (N,)."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.8e-3, 1.2e-3, n)
    surfaces = _surfaces()
    # the first grain: touching the plane, the shell and the end wall at -L/2
    r0 = np.array([-0.5 * DRUM["length"] + radius[0], 2.5e-3, -5.5e-3])
    targets = [rng.uniform(*WALL_BAND) for _ in range(3)]
    for _ in range(100):
        for s, target in zip(surfaces[:3], targets):
            delta, normal, _, _ = ref.wall_geometry(s, r0, radius[0])
            r0 = r0 + (delta - target) * normal
    pos = [r0]
    while len(pos) < n:
        k = len(pos)
        best, best_contacts = None, None
        for attempt in range(2000):
            cand = _candidate(rng, np.array(pos), radius, k)
            if cand is None:
                continue
            # snap onto a nearby wall now and then, so that walls get many contacts
            for delta, normal in _wall_deltas(surfaces, cand, radius[k]):
                if abs(delta) < 0.5 * radius[k] and rng.uniform() < 0.7:
                    cand = cand + (delta - rng.uniform(*WALL_BAND)) * normal
            d = np.linalg.norm(np.array(pos) - cand, axis=1)
            pair_delta = radius[:k] + radius[k] - d
            wall_delta = [delta for delta, _ in _wall_deltas(surfaces, cand, radius[k])]
            if not all(_admissible(x, PAIR_BAND) for x in pair_delta):
                continue
            if not all(_admissible(x, WALL_BAND) for x in wall_delta):
                continue
            grains = int(np.sum(pair_delta > 0))
            walls = int(np.sum(np.array(wall_delta) > 0))
            if grains == 0 or (k < WALL_LAYER and walls == 0):
                continue
            if k == n - 1 and (grains, walls) != (1, 0):
                continue            # the last grain touches one grain only (see below)
            # most contacts first, then closest to the first grain (a compact cluster)
            contacts = (grains + walls, -np.linalg.norm(cand - r0))
            if best is None or contacts > best_contacts:
                best, best_contacts = cand, contacts
            if attempt >= 40 and best is not None:
                break
        assert best is not None, "no admissible place for a grain; change the seed"
        pos.append(best)
    position = np.array(pos)
    velocity = rng.normal(0.0, 0.3, (n, 3))
    spin = rng.normal(0.0, 300.0, (n, 3))
    # one contact ends during the steps: a grain touching one other grain only moves away from
    # it, so that their overlap goes delta_0 -> (delta_0 - 1.5 um) / 2 -> -1.5 um in two steps
    leaf = n - 1
    d = np.linalg.norm(position[:leaf] - position[leaf], axis=1)
    overlap = radius[:leaf] + radius[leaf] - d
    partner = int(np.argmax(overlap))
    normal = (position[leaf] - position[partner]) / d[partner]
    speed = (overlap[partner] + 1.5e-6) / (2 * DT)
    velocity[leaf] = velocity[partner] + speed * normal
    return position, velocity, spin, radius, rng.bit_generator.state


def random_histories(rng, contacts, coef, effects):
    """A random history for each contact: random 3-D directions (not in the tangent plane),
    lengths between 0.1 and 2 times the spring's value at the cap, so that some contacts
    slide and others stick."""
    hist = {}
    for key, res in contacts.items():
        c = res["coef"]
        f_n = max(res["f_n"], 0.3 * c["k_n"] * res["delta"])     # clamped contacts too
        h = {}
        if effects["tangential"]:
            u = rng.normal(size=3)
            h["xi_t"] = u / np.linalg.norm(u) * rng.uniform(0.1, 2.0) * c["mu"] * f_n / c["k_t"]
        if effects["rolling"] == "sds":
            u = rng.normal(size=3)
            cap = c["mu_r"] * f_n * res["r_star"]
            h["theta_r"] = u / np.linalg.norm(u) * rng.uniform(0.1, 2.0) * cap / c["k_r"]
        if effects.get("twisting") == "sds":
            h["theta_tw"] = rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 2.0) * c["mu_tw"] * f_n / c["k_tw"]
        hist[key] = h
    return hist


def _touching(position, radius, surfaces, coef):
    """Contacts of the initial state with the numbers random_histories needs."""
    out_pairs, out_walls = {}, {}
    n = len(position)
    for i in range(n):
        for j in range(i + 1, n):
            delta = radius[i] + radius[j] - np.linalg.norm(position[i] - position[j])
            if delta > 0:
                out_pairs[(i, j)] = {"delta": delta, "f_n": coef["k_n"] * delta, "coef": coef,
                                     "r_star": radius[i] * radius[j] / (radius[i] + radius[j])}
        for s, surface in enumerate(surfaces):
            delta = ref.wall_geometry(surface, position[i], radius[i])[0]
            c = surface.get("coef", coef)
            if delta > 0:
                out_walls[(i, s)] = {"delta": delta, "f_n": c["k_n"] * delta, "coef": c, "r_star": radius[i]}
    return out_pairs, out_walls


# ------------------------------------------------------------------ the simulator's side
def _history_fields(holder, names):
    return {name: getattr(holder, name) for name in names if getattr(holder, name, None) is not None}


def write_histories(sim, names, pair_hist, wall_hist):
    """Put the histories into the contact pool's slots (after the lists were built, before the
    first step) and into the per-grain wall histories."""
    pool = sim.pool
    count, partner = pool.count.to_numpy(), pool.partner.to_numpy()
    fields = _history_fields(pool, names)
    assert set(fields) == set(names), f"the pool holds {sorted(fields)}, the case needs {sorted(names)}"
    for name in fields:
        values = pool.dense(name)
        values[...] = 0
        for i in range(sim.n_particles):
            for k in range(count[i]):
                h = pair_hist.get((i, int(partner[i, k])))
                if h is not None:
                    values[i, k] = h[name]
        pool.set_dense(name, values)
    wall_fields = _history_fields(sim._wall_set, names)
    assert set(wall_fields) == set(names)
    for name, field in wall_fields.items():
        values = field.to_numpy()
        values[...] = 0
        for (i, s), h in wall_hist.items():
            values[i, s] = h[name]
        field.from_numpy(values)


def read_histories(sim, names):
    """{(i, j): {name: value}} of every listed pair and {(i, s): {...}} of every grain and wall."""
    pool = sim.pool
    count, partner = pool.count.to_numpy(), pool.partner.to_numpy()
    fields = {name: pool.dense(name) for name in _history_fields(pool, names)}
    pairs = {}
    for i in range(sim.n_particles):
        for k in range(count[i]):
            pairs[(i, int(partner[i, k]))] = {name: np.array(v[i, k], dtype=np.float64)
                                              for name, v in fields.items()}
    walls = {}
    wall_fields = {name: f.to_numpy() for name, f in _history_fields(sim._wall_set, names).items()}
    if wall_fields:
        n_surfaces = next(iter(wall_fields.values())).shape[1]
        for i in range(sim.n_particles):
            for s in range(n_surfaces):
                walls[(i, s)] = {name: np.array(v[i, s], dtype=np.float64) for name, v in wall_fields.items()}
    return pairs, walls


# ------------------------------------------------------------------ the cases
@dataclasses.dataclass(frozen=True)
class Case:
    tangential: bool = True
    rolling: str | None = None
    limit_damping: bool = True
    twisting: str | None = None
    wall_material: bool = False

    def effects_dict(self):
        return {"tangential": self.tangential, "rolling": self.rolling, "limit_damping": self.limit_damping,
                "twisting": self.twisting}

    def history_names(self):
        names = []
        if self.tangential:
            names.append("xi_t")
        if self.rolling == "sds":
            names.append("theta_r")
        if self.twisting == "sds":
            names.append("theta_tw")
        return tuple(names)


needs_twisting = pytest.mark.skipif(not _has_twisting(), reason="td.Effects(twisting=...) has not landed")
needs_wall_material = pytest.mark.skipif(
    not _has_wall_material(), reason="td.PlaneWall(material=...), td.Drum(material=...) have not landed")

CASES = {
    "normal_clamped": Case(tangential=False),
    "tangential": Case(),
    "rolling_sds": Case(rolling="sds"),
    "rolling_viscous_literal_normal": Case(rolling="viscous", limit_damping=False),
    "twisting_sds": Case(rolling="sds", twisting="sds"),
    "wall_material": Case(rolling="sds", twisting="sds" if _has_twisting() else None, wall_material=True),
}
# coefficients made 30 % wrong in the reference, which must then disagree with the simulator
PERTURBED = {
    "normal_clamped": [("k_n", "grains"), ("gamma_n", "grains")],
    "tangential": [("k_t", "grains"), ("gamma_t", "grains"), ("mu", "grains")],
    "rolling_sds": [("k_r", "grains"), ("gamma_r", "grains"), ("mu_r", "grains"), ("gamma_t", "grains")],
    "rolling_viscous_literal_normal": [("eta_r", "grains"), ("gamma_t", "grains"), ("gamma_n", "grains")],
    "twisting_sds": [("k_tw", "grains"), ("gamma_tw", "grains"), ("mu_tw", "grains"), ("k_r", "grains")],
    "wall_material": [(name, "walls") for name in ("k_n", "gamma_n", "k_t", "gamma_t", "mu", "k_r", "gamma_r",
                                                   "mu_r")]
    + [("k_n", "grains"), ("k_n", "plane"), ("k_n", "shell"), ("k_n", "end"), ("mu", "end")],
}
MARKS = {"twisting_sds": [needs_twisting], "wall_material": [needs_wall_material]}


def _coefficients(case):
    coef = {k: MATERIAL[k] for k in MATERIAL if k not in ("density", "radius")}
    if _has_twisting():
        coef |= TWIST
    return coef


def make_simulation(case, position, velocity, spin, radius):
    mat_kwargs = dict(MATERIAL) | (TWIST if _has_twisting() else {})
    material = td.Material(**mat_kwargs)
    eff_kwargs = dict(tangential=case.tangential, rolling=case.rolling, gravity=GRAVITY,
                      limit_damping=case.limit_damping)
    if case.twisting is not None:
        eff_kwargs["twisting"] = case.twisting
    # sort_every=0: the case writes and reads the histories in the fields by grain index
    sim = td.Simulation(material, td.Effects(**eff_kwargs), dt=DT, precision="f64", origin=(0.0, 0.0, 0.0),
                        sort_every=0)
    plane, drum = dict(PLANE), dict(DRUM)
    if case.wall_material:        # wall materials: the grains' with other contact coefficients
        plane["material"] = dataclasses.replace(material, **_wall_coefficients(WALL_MATERIAL))
        drum["material"] = dataclasses.replace(material, **_wall_coefficients(DRUM_MATERIAL))
        if _has_end_wall_material():
            drum["end_wall_material"] = dataclasses.replace(material, **_wall_coefficients(END_WALL_MATERIAL))
    sim.add_wall(td.PlaneWall(**plane))
    sim.add_wall(td.Drum(**drum, end_walls=True))
    sim.add_particles(position, velocity=velocity, angular_velocity=spin, radius=radius)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)     # "pairs of grains start overlapping": meant
        sim.build()
    return sim


def _error(diff, scale):
    """|diff| / scale per row (0 where both vanish, inf where only the scale does)."""
    d = np.linalg.norm(np.atleast_2d(diff), axis=-1)
    return np.where(scale > 0, d / np.where(scale > 0, scale, 1.0), np.where(d > 0, np.inf, 0.0))


def compare(snap, code_pairs, code_walls, expected, names):
    """The errors of the simulator's step against ``expected`` (a reference_step result):
    {"force", "torque": per-grain errors; "force_plain", "torque_plain"; each history name:
    per-contact errors}, and a list of problems (contacts missing from the simulator's lists,
    histories of contacts not in touch that were not dropped)."""
    errors, problems = {}, []
    for load in ("force", "torque"):
        errors[load] = _error(snap[load] - expected[load], expected[f"{load}_scale"])
        errors[f"{load}_plain"] = _error(snap[load] - expected[load], np.linalg.norm(expected[load], axis=1))
    for kind, code, exp in (("pair", code_pairs, expected["pairs"]), ("wall", code_walls, expected["walls"])):
        for key, h_code in code.items():
            for name in names:
                if key in exp:
                    err = _error(h_code[name] - exp[key][name], np.array([exp[key][f"scale_{name}"]]))[0]
                    errors.setdefault(name, {})[(kind, key)] = err
                elif not np.all(h_code[name] == 0):
                    problems.append(f"{name} of {kind} {key}, not in touch, is {h_code[name]} (not dropped)")
        if names:
            missing = set(exp) - set(code)
            if missing:
                problems.append(f"{kind} contacts in touch but not in the simulator's lists: "
                                f"{sorted(missing)}")
    return errors, problems


def largest(errors) -> float:
    return max(float(np.max(list(e.values()) if isinstance(e, dict) else e)) for k, e in errors.items()
               if not k.endswith("_plain"))


def check_step(sim, case, state, surfaces, coef, pair_hist, wall_hist, report, perturbations=()):
    """One step of the simulator against the reference from the same input; the largest errors
    go into ``report``. ``perturbations``: (coefficient, factor, where) whose reference (with
    that coefficient wrong for "grains", "walls" or the walls of one kind, "plane", "shell",
    "end") must disagree; their errors go into ``report``."""
    effects = case.effects_dict()
    names = case.history_names()
    expected = ref.reference_step(state, surfaces, coef, effects, DT, pair_hist, wall_hist)
    sim.step(1)
    snap = sim.snapshot()
    code_pairs, code_walls = read_histories(sim, names)
    errors, problems = compare(snap, code_pairs, code_walls, expected, names)
    assert not problems, "; ".join(problems)
    for load in ("force", "torque"):
        err = errors[load]
        worst = int(np.argmax(err))
        report[load] = max(report.get(load, 0.0), float(err.max()))
        report[f"{load}_plain"] = max(report.get(f"{load}_plain", 0.0), float(errors[f"{load}_plain"].max()))
        assert err.max() <= TOL, (
            f"{load} of grain {worst}: code {snap[load][worst]}, reference {expected[load][worst]}, "
            f"error {err[worst]:.3g} of the sum of its contacts' loads")
    for name in names:
        (kind, key), err = max(errors[name].items(), key=lambda kv: kv[1])
        report[name] = max(report.get(name, 0.0), float(err))
        exp = expected["pairs" if kind == "pair" else "walls"][key][name]
        code = (code_pairs if kind == "pair" else code_walls)[key][name]
        assert err <= TOL, f"{name} of {kind} {key}: code {code}, reference {exp}, error {err:.3g}"
    for coefficient, factor, where in perturbations:
        wrong_coef = coef | {coefficient: coef[coefficient] * factor} if where == "grains" else coef
        wrong_surfaces = [
            s | {"coef": s["coef"] | {coefficient: s["coef"][coefficient] * factor}}
            if "coef" in s and where in ("walls", s["kind"]) else s for s in surfaces]
        wrong = ref.reference_step(state, wrong_surfaces, wrong_coef, effects, DT, pair_hist, wall_hist)
        wrong_errors = compare(snap, code_pairs, code_walls, wrong, names)[0]
        report[f"{coefficient}({where}) x{factor}"] = largest(wrong_errors)
    # MODEL.md step 3 with the simulator's own loads
    new = ref.integrate(state, snap["force"], snap["torque"], MATERIAL["density"], GRAVITY, DT)
    for key in ("velocity", "angular_velocity", "position", "angle"):
        scale = np.abs(state[key]).max() + np.abs(new[key] - state[key]).max()
        err = np.abs(snap[key] - new[key]).max() / scale
        report["integration"] = max(report.get("integration", 0.0), float(err))
        assert err <= 1e-14, f"{key} after the step is off the symplectic Euler update by {err:.3g}"
    new_state = {k: snap[k] for k in ("position", "velocity", "angular_velocity", "angle", "radius")}
    carried_pairs = {key: code_pairs.get(key, {}) for key in expected["pairs"]}
    carried_walls = {key: code_walls.get(key, {}) for key in expected["walls"]}
    return expected, new_state, carried_pairs, carried_walls


def _branch_counts(expected):
    counts = {}
    margins = []
    for kind, contacts in (("pair", expected["pairs"]), ("wall", expected["walls"])):
        counts[kind] = len(contacts)
        for res in contacts.values():
            d = res["diag"]
            for flag in ("clamped", "pull", "sliding", "rolling_slip", "twist_slip"):
                if flag in d:
                    counts[flag] = counts.get(flag, 0) + int(d[flag])
                    counts[f"not_{flag}"] = counts.get(f"not_{flag}", 0) + int(not d[flag])
            margins.append(d["bracket_scale"])
            for ratio in ("t_ratio", "r_ratio", "tw_ratio"):
                if ratio in d and math.isfinite(d[ratio]):
                    margins.append(abs(d[ratio] - 1.0))
    return counts, min(margins)


def run_case(case, perturbations=()):
    """Build the scene for ``case``, give it random histories, and check STEPS steps; returns
    the report of the largest errors and the branch counts of the first step. On the first
    step, the references with each coefficient of ``perturbations`` wrong are computed too
    (their errors are in the report under the perturbation's name)."""
    position, velocity, spin, radius, rng = build_cluster()
    coef = _coefficients(case)
    surfaces = _surfaces(case.wall_material)
    pairs0, walls0 = _touching(position, radius, surfaces, coef)
    pair_hist = random_histories(rng, pairs0, coef, case.effects_dict())
    wall_hist = random_histories(rng, walls0, coef, case.effects_dict())
    sim = make_simulation(case, position, velocity, spin, radius)
    write_histories(sim, case.history_names(), pair_hist, wall_hist)
    snap = sim.snapshot()
    np.testing.assert_array_equal(snap["position"], position)      # origin 0: positions exact
    state = {k: snap[k] for k in ("position", "velocity", "angular_velocity", "angle", "radius")}
    report, counts, before = {}, None, None
    for step in range(STEPS):
        expected, state, pair_hist, wall_hist = check_step(
            sim, case, state, surfaces, coef, pair_hist, wall_hist, report,
            perturbations if step == 0 else ())
        # no overlap within round-off of zero: whether a pair touches is beyond doubt
        assert expected["closest_to_touching"] > 1e-7, expected["closest_to_touching"]
        if step == 0:
            counts, margin = _branch_counts(expected)
            assert margin > 1e-6, f"a branch decision is within {margin:.2g} of its threshold"
        else:
            counts["ended"] = counts.get("ended", 0) + len(set(before) - set(expected["pairs"]))
            counts["started"] = counts.get("started", 0) + len(set(expected["pairs"]) - set(before))
        before = expected["pairs"]
    return report, counts


@pytest.mark.parametrize("name", [pytest.param(k, marks=MARKS.get(k, [])) for k in CASES])
def test_one_step_matches_the_numpy_reference(name):
    case = CASES[name]
    perturbations = [(coefficient, 1.3, where) for coefficient, where in PERTURBED[name]]
    report, counts = run_case(case, perturbations)
    print(f"\n{name}: contacts {counts}; largest errors {({k: f'{v:.2e}' for k, v in report.items()})}")
    # the scene covers what the case is about
    assert counts["pair"] >= 80 and counts["wall"] >= 10 and counts["ended"] >= 1
    if case.limit_damping:
        assert counts["clamped"] >= 5 and counts["not_clamped"] >= 50 and counts["pull"] == 0
    else:
        assert counts["pull"] >= 5 and counts["not_pull"] >= 50
    if case.tangential:
        assert counts["sliding"] >= 20 and counts["not_sliding"] >= 20
    if case.rolling == "sds":
        assert counts["rolling_slip"] >= 20 and counts["not_rolling_slip"] >= 20
    if case.twisting == "sds":
        assert counts["twist_slip"] >= 20 and counts["not_twist_slip"] >= 20
    # and it can fail: each coefficient 30 % wrong in the reference is seen
    for coefficient, factor, where in perturbations:
        seen = report[f"{coefficient}({where}) x{factor}"]
        assert seen > 1e6 * TOL, \
            f"a 30 % error in {coefficient} ({where}) changes the result by only {seen:.2g}"


def test_scene_touches_every_wall_surface():
    position, _, _, radius, _ = build_cluster()
    _, walls = _touching(position, radius, _surfaces(), _coefficients(Case()))
    per_surface = np.bincount([s for _, s in walls], minlength=4)
    assert per_surface[0] >= 3 and per_surface[1] >= 3 and per_surface[2] >= 3 and per_surface[3] == 0
