"""An independent, slow NumPy implementation of the physics contract (MODEL.md).

Written from the contract's formulas, one contact at a time, in plain NumPy,
without reading or calling taichi_dem: the golden-force test
(tests/test_golden_forces.py) checks the simulator's forces, torques and
contact histories of one step against it.

Conventions (all from MODEL.md, "Contact geometry" and "Walls"):

* a grain pair is stored once, as (i, j) with i < j; ``n`` points from j to i
  and the pair's histories are those of "particle i, particle j" in MODEL.md;
* a wall surface is a partner of infinite mass and radius; ``n`` points from
  the wall into the grain, ``R* = R_i``, the wall's velocity at the contact
  point ``p = r_i - R_i n`` replaces ``v_j + R_j (omega_j x n)``, the wall's
  angular velocity replaces ``omega_j`` in ``omega_rel``.

Besides the loads and the new histories, every contact reports which branch
it took (sliding or sticking, clamped or not) and the distance of its trial
value from the cap, so the test can check that the scene covers every branch
and that no branch decision is within round-off of flipping.
"""
from __future__ import annotations

import math

import numpy as np

# the contact coefficients a material carries (MODEL.md, Table 1 and "Twisting resistance")
COEFFICIENTS = ("k_n", "gamma_n", "k_t", "gamma_t", "mu", "eta_r", "k_r", "gamma_r", "mu_r",
                "k_tw", "gamma_tw", "mu_tw")


def norm(a) -> float:
    return math.sqrt(float(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]))


def into_tangent_plane(h, n):
    """MODEL.md: project ``h`` onto the plane normal to ``n`` and rescale it to its old length
    (zero when nothing is left in the plane)."""
    p = h - float(np.dot(h, n)) * n
    length_p = norm(p)
    if length_p == 0.0:
        return np.zeros(3)
    return p * (norm(h) / length_p)


def spring_dashpot_slider(history, rate, cap, k, gamma, dt):
    """The common law of eqs. (3)-(4) and (5)-(6) (vectors) after the history was turned:

    ``history += rate dt``; trial ``-k history - gamma rate``; capped at ``cap`` keeping the
    trial direction; while slipping, the history is reset to ``-(load + gamma rate) / k``.
    Returns (load, new history, slipping, |trial| / cap, round-off scale of the history).
    """
    h = history + rate * dt
    trial = -k * h - gamma * rate
    size = norm(trial)
    # the numbers the new history is formed from, for a round-off scale
    scale = norm(history) + norm(rate) * dt
    ratio = math.inf if cap == 0.0 and size > 0.0 else (size / cap if cap > 0.0 else 0.0)
    if size > cap:
        load = trial * (cap / size)
        if k > 0.0:
            h = -(load + gamma * rate) / k
            scale = max(scale, (norm(load) + gamma * norm(rate)) / k)
        return load, h, True, ratio, scale
    return trial, h, False, ratio, scale


def contact(delta, n, v_ij, spin_i, spin_j, omega_rel, r_star, hist, coef, effects, dt):
    """Loads of one contact on grain i, from MODEL.md.

    Args:
        delta, n: overlap [m] (> 0) and unit normal from the partner to i.
        v_ij: v_i minus the partner's velocity (for a wall: its velocity at the contact point).
        spin_i, spin_j: ``R_i (omega_i x n)`` and ``R_j (omega_j x n)`` (zero for a wall).
        omega_rel: ``omega_i - omega_j`` (a wall: its angular velocity for omega_j).
        r_star: R* [m]; hist: dict of the contact's histories before the step (missing: zero).
        coef: dict of coefficients; effects: dict with "tangential", "rolling", "twisting",
            "limit_damping".
    Returns a dict: "force" on i, "lever" (tangential moment per unit lever arm,
    ``-(n x F_t)``), "roll" (rolling torque on i), "twist" (twisting torque on i), the new
    histories under their names, and diagnostics.
    """
    out = {"lever": np.zeros(3), "roll": np.zeros(3), "twist": np.zeros(3), "diag": {}}
    # normal, eq. (1)
    v_n = float(np.dot(v_ij, n))
    bracket = coef["k_n"] * delta - coef["gamma_n"] * v_n
    clamped = effects["limit_damping"] and bracket < 0.0
    f_n = 0.0 if clamped else bracket
    f_n_abs = abs(f_n)
    force = f_n * n
    out["diag"]["clamped"] = clamped
    out["diag"]["pull"] = f_n < 0.0
    out["diag"]["bracket_scale"] = abs(bracket) / (coef["k_n"] * delta + coef["gamma_n"] * abs(v_n))
    out["scale_force"] = f_n_abs
    # tangential, eqs. (2)-(4)
    if effects["tangential"]:
        v_t = v_ij - v_n * n - spin_i - spin_j
        xi = into_tangent_plane(hist.get("xi_t", np.zeros(3)), n)
        f_t, xi, sliding, ratio, scale = spring_dashpot_slider(
            xi, v_t, coef["mu"] * f_n_abs, coef["k_t"], coef["gamma_t"], dt)
        force = force + f_t
        out["lever"] = -np.cross(n, f_t)
        out["xi_t"] = xi
        out["scale_xi_t"] = scale
        out["scale_force"] += norm(f_t)
        out["diag"]["sliding"] = sliding
        out["diag"]["t_ratio"] = ratio
    # rolling, eqs. (5)-(6), on the bending part of the relative rotation
    omega_roll = omega_rel - float(np.dot(omega_rel, n)) * n
    if effects["rolling"] == "sds":
        theta = into_tangent_plane(hist.get("theta_r", np.zeros(3)), n)
        tau, theta, slipping, ratio, scale = spring_dashpot_slider(
            theta, omega_roll, coef["mu_r"] * f_n_abs * r_star, coef["k_r"], coef["gamma_r"], dt)
        out["roll"] = tau
        out["theta_r"] = theta
        out["scale_theta_r"] = scale
        out["diag"]["rolling_slip"] = slipping
        out["diag"]["r_ratio"] = ratio
    elif effects["rolling"] == "viscous":
        out["roll"] = -coef["eta_r"] * omega_roll
    # twisting (optional), scalar spring-dashpot-slider about n
    if effects.get("twisting") == "sds":
        omega_tw = float(np.dot(omega_rel, n))
        theta_tw = float(hist.get("theta_tw", 0.0)) + omega_tw * dt
        trial = -coef["k_tw"] * theta_tw - coef["gamma_tw"] * omega_tw
        cap = coef["mu_tw"] * f_n_abs
        scale = abs(float(hist.get("theta_tw", 0.0))) + abs(omega_tw) * dt
        slipping = abs(trial) > cap
        out["diag"]["tw_ratio"] = math.inf if cap == 0.0 else abs(trial) / cap
        moment = trial
        if slipping:
            moment = math.copysign(cap, trial)
            if coef["k_tw"] > 0.0:
                theta_tw = -(moment + coef["gamma_tw"] * omega_tw) / coef["k_tw"]
                scale = max(scale, (abs(moment) + coef["gamma_tw"] * abs(omega_tw)) / coef["k_tw"])
        out["twist"] = moment * n
        out["theta_tw"] = theta_tw
        out["scale_theta_tw"] = scale
        out["diag"]["twist_slip"] = slipping
    out["force"] = force
    return out


def wall_geometry(surface, r, radius):
    """Overlap, normal (wall to grain), wall velocity at the contact point and the wall's
    angular velocity, for a wall surface described by a dict (see ``reference_step``)."""
    kind = surface["kind"]
    if kind == "plane":
        normal = np.asarray(surface["normal"], float)
        delta = radius - float(np.dot(r - np.asarray(surface["point"], float), normal))
        return delta, normal, np.zeros(3), np.zeros(3)
    c = np.asarray(surface["center"], float)
    axis = np.asarray(surface["axis"], float)
    omega = surface["omega"] * axis
    q = r - c
    z = float(np.dot(q, axis))
    if kind == "shell":
        q_r = q - z * axis
        rho = norm(q_r)
        n = -q_r / rho
        delta = rho + radius - surface["radius"]
    elif kind == "end":            # side -1: the wall at -L/2 (normal +axis), +1: at +L/2
        sign = -surface["side"]
        n = sign * axis
        delta = radius - (0.5 * surface["length"] + sign * z)
    else:
        raise ValueError(kind)
    p = r - radius * n                                  # the contact point (MODEL.md)
    return delta, n, np.cross(omega, p - c), omega


def reference_step(state, surfaces, coef, effects, dt, pair_hist, wall_hist):
    """Forces, torques and new histories of one step, MODEL.md step 2.

    Args:
        state: dict of "position", "velocity", "angular_velocity" (N, 3) and "radius" (N,).
        surfaces: list of wall surfaces, each a dict with "kind" ("plane": "point", "normal";
            "shell": "center", "axis", "radius", "omega"; "end": "center", "axis", "length",
            "side" = -1 or +1, "omega") and optionally "coef" (the wall's own coefficients).
        coef: the grains' coefficients (dict); effects: dict (see ``contact``).
        pair_hist: {(i, j): {name: value}} for i < j: histories carried into this step.
        wall_hist: {(i, s): {name: value}}: histories of grain i with surface s.
    Returns a dict: "force", "torque" (N, 3), their round-off scales "force_scale",
    "torque_scale" (N,) (sum of the magnitudes of the terms summed), "pairs" and "walls":
    {key: contact result} of the contacts in touch, and "closest_to_touching": the smallest
    |overlap| / (R_i + R_j) (R_i for a wall) of any grain pair or grain-wall pair.
    """
    r = np.asarray(state["position"], float)
    v = np.asarray(state["velocity"], float)
    w = np.asarray(state["angular_velocity"], float)
    rad = np.asarray(state["radius"], float)
    n_grains = len(r)
    force = np.zeros((n_grains, 3))
    torque = np.zeros((n_grains, 3))
    f_scale = np.zeros(n_grains)
    t_scale = np.zeros(n_grains)
    pairs, walls = {}, {}
    closest = math.inf          # smallest |delta| / (R_i + R_j) over pairs and walls within 10 % of touching
    for i in range(n_grains):
        for j in range(i + 1, n_grains):
            d = r[i] - r[j]
            dist = norm(d)
            delta = rad[i] + rad[j] - dist
            if abs(delta) < 0.1 * (rad[i] + rad[j]):
                closest = min(closest, abs(delta) / (rad[i] + rad[j]))
            if delta <= 0.0:
                continue            # no contact: any history is dropped
            n = d / dist
            res = contact(delta, n, v[i] - v[j], rad[i] * np.cross(w[i], n), rad[j] * np.cross(w[j], n),
                          w[i] - w[j], rad[i] * rad[j] / (rad[i] + rad[j]), pair_hist.get((i, j), {}),
                          coef, effects, dt)
            pairs[(i, j)] = res
            t_i = rad[i] * res["lever"] + res["roll"] + res["twist"]
            t_j = rad[j] * res["lever"] - res["roll"] - res["twist"]
            force[i] += res["force"]
            force[j] -= res["force"]
            torque[i] += t_i
            torque[j] += t_j
            f_scale[i] += res["scale_force"]
            f_scale[j] += res["scale_force"]
            t_lever = norm(res["lever"])
            t_rest = norm(res["roll"]) + norm(res["twist"])
            t_scale[i] += rad[i] * t_lever + t_rest
            t_scale[j] += rad[j] * t_lever + t_rest
    for i in range(n_grains):
        for s, surface in enumerate(surfaces):
            delta, n, v_wall, omega_wall = wall_geometry(surface, r[i], rad[i])
            if abs(delta) < 0.1 * rad[i]:
                closest = min(closest, abs(delta) / rad[i])
            if delta <= 0.0:
                continue
            res = contact(delta, n, v[i] - v_wall, rad[i] * np.cross(w[i], n), np.zeros(3),
                          w[i] - omega_wall, rad[i], wall_hist.get((i, s), {}),
                          surface.get("coef", coef), effects, dt)
            walls[(i, s)] = res
            force[i] += res["force"]
            torque[i] += rad[i] * res["lever"] + res["roll"] + res["twist"]
            f_scale[i] += res["scale_force"]
            t_scale[i] += rad[i] * norm(res["lever"]) + norm(res["roll"]) + norm(res["twist"])
    return {"force": force, "torque": torque, "force_scale": f_scale, "torque_scale": t_scale,
            "pairs": pairs, "walls": walls, "closest_to_touching": closest}


def integrate(state, force, torque, density, gravity, dt):
    """MODEL.md step 3, symplectic Euler: v += dt F/m (+ dt g), omega += dt tau/I, then
    r += dt v, theta += dt omega with the new v and omega."""
    rad = np.asarray(state["radius"], float)
    mass = 4.0 / 3.0 * math.pi * density * rad**3
    inertia = 0.4 * mass * rad**2
    g = np.zeros(3) if gravity is None else np.asarray(gravity, float)
    v = state["velocity"] + dt * force / mass[:, None] + dt * g
    w = state["angular_velocity"] + dt * torque / inertia[:, None]
    return {"velocity": v, "angular_velocity": w, "position": state["position"] + dt * v,
            "angle": state["angle"] + dt * w}
