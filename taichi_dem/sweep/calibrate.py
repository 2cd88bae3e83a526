"""Calibration: the values of one or two parameters that make the drum's dynamic angle of
repose match measured angles, at one or more speeds, run on the sweep.

    taichi-dem calibrate SPEC.toml --out DIR     # or: taichi_dem.sweep.calibrate.run(spec, "DIR")

The spec is a sweep spec (``scene = "drum"`` and ``[options]``) with, instead of a grid:

    [parameters]                # one or two parameters to find, each with its bounds
    mu_r = [0.0, 0.3]
    [[targets]]                 # the measured angles, each at its conditions (scene options)
    rpm = 15
    angle_deg = 28.4
    angle_se_deg = 0.5          # the measurement's standard error [deg] (default 0)
    [calibrate]                 # optional: the method's settings
    rounds = 3                  # rounds of runs (default 3)
    values = 4                  # values per parameter in a round (default 4; 3 for two parameters)

Method: a response-surface search (Box and Wilson's idea, derivative-free). Each round
runs, as one sweep, every target's conditions at ``values`` evenly spaced values of each
parameter across the current box (their full factorial for two parameters; staggered in
later rounds, so no value runs twice), all points in parallel. Per target, a weighted
least-squares plane through the runs inside the box (weights 1 / variance of each run's
angle, the variances scaled up by the fit's reduced chi-square when the scatter is
larger) predicts the angle; the estimate is the parameter value, kept within the bounds,
that makes the predictions meet the targets in the weighted least-squares sense, each
target weighted by the variance of its measurement plus the prediction's variance there.
Its standard error propagates the same variances through the fitted slopes. The next box
is centred on the estimate, half as wide, but never narrower than 3 standard errors
either side: near the answer the plane is a good model, and the runs of earlier rounds
that fall inside the box still count. A derivative-free optimiser library (Nelder-Mead,
CMA-ES, Bayesian optimisation) would spend its runs one or a few at a time on a noisy
objective; here the model is a linear fit, a few lines of numpy, and every round is a
parallel sweep that resumes after an interruption like any other (the runs of all rounds
are the rows of ``DIR/results.csv``).

Writes ``DIR/calibration.csv`` (one row per round: box, estimate, standard error, runs)
and ``DIR/calibration.json`` (the answer).
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os

import numpy as np

from ..io.atomic import write_text
from . import runner
from .results import read
from .spec import Spec, SpecError, _kind, canonical, check, check_value, make_point, read_spec

#: A run's angle standard error is taken as at least this [deg] in the weights (a run
#: too short for blocks reports 0).
MIN_RUN_SE_DEG = 0.05


@dataclasses.dataclass(frozen=True)
class Target:
    conditions: dict            # scene options that set the experiment (rpm, fill, ...)
    angle_deg: float
    angle_se_deg: float = 0.0


@dataclasses.dataclass(frozen=True)
class CalibrationSpec:
    sweep: Spec                 # the scene and its fixed options
    bounds: dict                # parameter -> (low, high)
    targets: tuple
    rounds: int = 3
    values: int = 4


def load(source) -> CalibrationSpec:
    """A checked calibration spec from a TOML file's path or its parsed dict."""
    if isinstance(source, CalibrationSpec):
        return source
    raw, name = read_spec(source, "calibration")
    if raw.get("grid") or raw.get("points"):
        raise SpecError("a calibration spec has [parameters] and [[targets]], not [grid] or [[points]]")
    if raw.get("scene") != "drum":
        raise SpecError(f"calibration matches drum angles: scene must be 'drum', got {raw.get('scene')!r}")
    sweep = check(raw, name, extra_tables=("parameters", "targets", "calibrate"))
    bounds = _bounds(sweep, raw.get("parameters"))
    targets = _targets(sweep, raw.get("targets"), bounds)
    settings = raw.get("calibrate", {})
    if not isinstance(settings, dict) or set(settings) - {"rounds", "values"}:
        raise SpecError(f"[calibrate] takes rounds and values, got {settings!r}")
    rounds = settings.get("rounds", 3)
    values = settings.get("values", 4 if len(bounds) == 1 else 3)
    for key, value, least in (("rounds", rounds, 1), ("values", values, 2)):
        if not isinstance(value, int) or isinstance(value, bool) or value < least:
            raise SpecError(f"calibrate.{key} must be an integer >= {least}, got {value!r}")
    spec = CalibrationSpec(sweep, bounds, targets, rounds, values)
    for params in design(bounds, 2):                    # what the scene refuses, before any run
        for t in targets:
            check({"scene": sweep.scene, "options": sweep.options, "points": [{**t.conditions, **params}]})
    return spec


def _bounds(sweep: Spec, table) -> dict:
    if not isinstance(table, dict) or not 1 <= len(table) <= 2:
        raise SpecError(f"[parameters] must name one or two parameters with their bounds, got {table!r}")
    bounds = {}
    for key, pair in table.items():
        if key in sweep.options:
            raise SpecError(f"parameters.{key} is also fixed in [options]")
        if not isinstance(pair, list) or len(pair) != 2:
            raise SpecError(f"parameters.{key} must be [low, high], got {pair!r}")
        for k, v in enumerate(pair):
            check_value(sweep.scene, f"parameters.{key}[{k}]", key, v)
        if _kind(sweep.scene, key) is not float:
            raise SpecError(f"parameters.{key}: only a number-valued option or Material field can be "
                            f"calibrated, and {key} is not one")
        if not isinstance(pair[0], (int, float)) or not pair[0] < pair[1]:
            raise SpecError(f"parameters.{key} must be two numbers, low < high, got {pair!r}")
        bounds[key] = (float(pair[0]), float(pair[1]))
    return bounds


def _targets(sweep: Spec, table, bounds) -> tuple:
    if not isinstance(table, list) or not table or not all(isinstance(t, dict) for t in table):
        raise SpecError("[[targets]] must list at least one measured angle (angle_deg and its conditions)")
    if len(table) < len(bounds):
        raise SpecError(f"{len(bounds)} parameters need at least {len(bounds)} targets, got {len(table)}")
    out = []
    for k, t in enumerate(table):
        t = dict(t)
        angle, se = t.pop("angle_deg", None), t.pop("angle_se_deg", 0.0)
        for key, v, least in (("angle_deg", angle, -math.inf), ("angle_se_deg", se, 0.0)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= least):
                raise SpecError(f"targets[{k}].{key} must be a finite number{' >= 0' if least == 0 else ''}, got {v!r}")
        for key, v in t.items():
            if key in bounds or key in sweep.options:
                raise SpecError(f"targets[{k}].{key} is also in [{'parameters' if key in bounds else 'options'}]")
            check_value(sweep.scene, f"targets[{k}].{key}", key, v)
        out.append(Target(t, float(angle), float(se)))
    return tuple(out)


def design(box: dict, values: int, round_index: int = 0) -> list[dict]:
    """Parameter values of one round, full factorial: ``values`` evenly spaced per parameter
    across the box, its ends included in the first round; later rounds stagger them
    (offsets by the golden ratio), so a box that did not shrink still gets new values."""
    if round_index == 0:
        axes = [np.linspace(lo, hi, values) for lo, hi in box.values()]
    else:
        offset = (round_index * 0.6180339887498949) % 1.0
        axes = [lo + (np.arange(values) + offset) / values * (hi - lo) for lo, hi in box.values()]
    return [dict(zip(box, map(float, p))) for p in itertools.product(*axes)]


def _sweep_of(spec: CalibrationSpec, points: list) -> Spec:
    s = spec.sweep
    return Spec(scene=s.scene, options=s.options, grid={}, points_list=tuple(points), name=s.name)


def fit(runs: list, targets: tuple, names: list, box: dict, bounds: dict | None = None) -> dict:
    """The estimate from ``runs`` (dicts: target index, parameter values, angle, se) in
    ``box`` (parameter -> (low, high)): a weighted plane per target, then the parameter
    values, kept within ``bounds`` (default: the box), where the planes meet the targets
    (weighted least squares).
    Returns ``value``, ``se`` (per parameter), the targets' fitted angles and each plane's
    reduced chi-square. (A quadratic surface, tried, reported standard errors that were too
    small on a curved response: 55 % of answers within one, not 68 %.)"""
    c = np.array([(box[n][0] + box[n][1]) / 2 for n in names])
    width = np.array([box[n][1] - box[n][0] for n in names])
    lo, hi = (np.array([(bounds or box)[n][e] for n in names]) - c for e in (0, 1))
    surfaces = []
    for j in range(len(targets)):
        mine = [r for r in runs if r["target"] == j]
        d = np.array([[r["params"][n] for n in names] for r in mine]) - c
        distinct = min(len(np.unique(d[:, k])) for k in range(len(names))) if len(mine) else 0
        x = np.hstack([np.ones((len(mine), 1)), d.reshape(len(mine), -1)])
        if len(mine) < x.shape[1] or distinct < 2 or np.linalg.matrix_rank(x) < x.shape[1]:
            raise ValueError(f"target {j} has {len(mine)} finished runs in the box, too few (or all in a line) "
                             f"for a fit of {', '.join(names)}: see the failed rows of results.csv")
        y = np.array([r["angle"] for r in mine])
        w = 1.0 / np.maximum([r["se"] for r in mine], MIN_RUN_SE_DEG) ** 2
        normal = x.T @ (w[:, None] * x)
        beta = np.linalg.solve(normal, x.T @ (w * y))
        dof = len(y) - len(beta)
        chi2 = float(np.sum(w * (y - x @ beta) ** 2) / dof) if dof > 0 else 1.0
        surfaces.append((beta, np.linalg.inv(normal) * max(1.0, chi2), chi2))
    slopes = np.array([b[1:] for b, _, _ in surfaces])
    d = np.zeros(len(names))
    for _ in range(20):                    # the weights depend on where the prediction is made
        f = np.concatenate([[1.0], d])
        predicted = np.array([b @ f for b, _, _ in surfaces])
        var = np.array([t.angle_se_deg**2 + f @ cov @ f for t, (_, cov, _) in zip(targets, surfaces)])
        normal = slopes.T @ (slopes / var[:, None])
        cov_d = np.linalg.pinv(normal)
        if np.linalg.cond(normal) > 1e12 or np.any(np.sqrt(np.diag(cov_d)) > 10 * width):
            raise ValueError(f"the angle does not change with {', '.join(names)} in the box "
                             f"(slopes {slopes.tolist()} deg per unit): cannot calibrate")
        gap = np.array([t.angle_deg for t in targets]) - predicted
        step = cov_d @ (slopes.T @ (gap / var))
        d = np.clip(d + step, lo, hi)
        if np.all(np.abs(step) < 1e-9 * width):
            break
    value = c + d
    fitted = [float(b @ np.concatenate([[1.0], d])) for b, _, _ in surfaces]
    return {"value": dict(zip(names, map(float, value))), "se": dict(zip(names, map(float, np.sqrt(np.diag(cov_d))))),
            "fitted_deg": fitted, "chi2": [sf[2] for sf in surfaces]}


def next_box(estimate: dict, box: dict, bounds: dict) -> dict:
    """Centred on the estimate, half as wide, never narrower than 3 standard errors either
    side nor wider than before, inside the bounds."""
    out = {}
    for n, (lo, hi) in box.items():
        half = min((hi - lo) / 2, max((hi - lo) / 4, 3 * estimate["se"][n]))
        centre = min(max(estimate["value"][n], bounds[n][0] + half), bounds[n][1] - half)
        out[n] = (max(bounds[n][0], centre - half), min(bounds[n][1], centre + half))
    return out


def calibrate(spec: CalibrationSpec, evaluate) -> dict:
    """The search itself. ``evaluate(points)`` runs a list of parameter dicts (conditions
    and parameter values) and returns, for each, ``(angle_deg, angle_se_deg)`` or
    ``None`` where the run failed."""
    names = list(spec.bounds)
    box = dict(spec.bounds)
    runs, history, estimate = [], [], None
    for k in range(spec.rounds):
        seen = {(r["target"], tuple(r["params"][n] for n in names)) for r in runs}
        batch = [(j, {**t.conditions, **values}) for values in design(box, spec.values, k)
                 for j, t in enumerate(spec.targets)
                 if (j, tuple(values[n] for n in names)) not in seen]      # a run is never counted twice
        for (j, params), result in zip(batch, evaluate([p for _, p in batch]) if batch else ()):
            if result is not None and all(math.isfinite(v) for v in result):
                runs.append({"target": j, "params": params, "angle": result[0], "se": result[1]})
        inside = [r for r in runs if all(box[n][0] - 1e-12 <= r["params"][n] <= box[n][1] + 1e-12 for n in names)]
        estimate = fit(inside, spec.targets, names, box, spec.bounds)
        history.append({"round": k + 1, "box": box, "runs": len(inside), **estimate})
        box = next_box(estimate, box, spec.bounds)
    at_bound = [n for n in names if min(abs(estimate["value"][n] - b) for b in spec.bounds[n])
                < 0.5 * estimate["se"][n]]
    return {"parameters": {n: (estimate["value"][n], estimate["se"][n]) for n in names}, "history": history,
            "runs": len(runs), "targets": spec.targets, "fitted_deg": estimate["fitted_deg"], "at_bound": at_bound}


def run(spec, out: str | None = None, **sweep_options) -> dict:
    """Calibrate ``spec`` (a TOML path or its dict) with every round a sweep into ``out``
    (default ``renders/sweeps/<spec name>``); ``sweep_options`` go to :func:`runner.run`."""
    spec = load(spec)
    out = os.path.abspath(out or runner.default_out(spec.sweep))

    def evaluate(points):
        runner.run(_sweep_of(spec, points), out, plot=False, **sweep_options)
        rows = {r["point"]: r for r in read(os.path.join(out, "results.csv"))}
        results = []
        for p in points:
            r = rows.get(make_point(spec.sweep.scene, canonical(spec.sweep.scene, {**spec.sweep.options, **p})).id)
            results.append((float(r["angle_deg"]), float(r["angle_se_deg"])) if r and r["status"] == "done" else None)
        return results

    result = calibrate(spec, evaluate)
    result.update(_write(out, spec, result))
    return result


def _write(out: str, spec: CalibrationSpec, result: dict) -> dict:
    names = list(spec.bounds)
    lines = [",".join(["round", "runs_in_box", *(f"{n}_{s}" for n in names for s in ("low", "high", "value", "se")),
                       *(f"target{j}_fitted_deg" for j in range(len(spec.targets)))])]
    for h in result["history"]:
        cells = [h["round"], h["runs"]] + [x for n in names for x in (*h["box"][n], h["value"][n], h["se"][n])]
        lines.append(",".join(str(c) if isinstance(c, int) else f"{c:.9g}" for c in cells + h["fitted_deg"]))
    csv_path, json_path = os.path.join(out, "calibration.csv"), os.path.join(out, "calibration.json")
    write_text(csv_path, "\n".join(lines) + "\n")
    write_text(json_path, json.dumps({
        "parameters": {n: {"value": v, "se": s} for n, (v, s) in result["parameters"].items()},
        "targets": [dataclasses.asdict(t) | {"fitted_deg": f} for t, f in zip(spec.targets, result["fitted_deg"])],
        "runs": result["runs"], "rounds": len(result["history"]), "at_bound": result["at_bound"]}, indent=1))
    return {"csv": csv_path, "json": json_path}


def describe(result: dict) -> str:
    """The answer, for the terminal."""
    lines = [f"{n} = {v:.4g} +- {s:.2g} (one standard error)" for n, (v, s) in result["parameters"].items()]
    for n in result["at_bound"]:
        lines.append(f"  {n} is at a bound of [parameters]: the answer may lie outside; widen the bounds")
    for t, f in zip(result["targets"], result["fitted_deg"]):
        lines.append(f"  target {t.conditions}: measured {t.angle_deg:.2f} +- {t.angle_se_deg:.2f} deg, "
                     f"model at the answer {f:.2f} deg")
    lines.append(f"{result['runs']} runs in {len(result['history'])} rounds; history: {result.get('csv', '-')}")
    return "\n".join(lines)
