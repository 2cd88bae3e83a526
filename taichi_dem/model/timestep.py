"""Contact time, restitution and the stability bound of symplectic Euler.

The closed forms and the modes are the chosen laws' own (each law module declares
them, :mod:`taichi_dem.laws.registry`); this module puts them together for a scene.
For the linear spring-dashpot pair (docs/model.md, "Time step"):
``m* = m_i m_j / (m_i + m_j)``, ``omega_0 = sqrt(k_n / m*)``,
``zeta = gamma_n / (2 sqrt(m* k_n))``, contact time
``t_c = pi / (omega_0 sqrt(1 - zeta^2))`` and restitution
``e = exp(-pi zeta / sqrt(1 - zeta^2))``. For the Hertz law (``Effects(normal="hertz")``,
:mod:`taichi_dem.laws.hertz`) the contact time depends on the impact speed ``v``:
``t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5)`` (undamped), at ``Material.impact_speed``
unless a ``speed`` is given.

Stability. Symplectic Euler on ``x'' + c x' + w^2 x = 0`` (velocity first,
then position with the new velocity) has the update matrix with trace
``2 - h c - h^2 w^2`` and determinant ``1 - h c``; the Jury conditions give
``h c < 2`` and ``h^2 w^2 + 2 h c < 4``, i.e.
``h < (sqrt(c^2 + 4 w^2) - c) / w^2`` (``2 / w`` undamped). The bound taken
is the smallest over the two-body modes of one contact between the two
smallest grains (the stiffest pair), one mode per slot switched on:

* normal, linear: ``w^2 = k_n / m*``, ``c = gamma_n / m*``;
* normal, Hertz: ``w^2 = 2 E* a_max / m*``, ``c = gamma_hz a_max / m*``, the tangent
  stiffness at the deepest overlap of an impact at ``Material.impact_speed``
  (``a_max = sqrt(R* delta_max)``);
* tangential, coupled to rotation: ``w^2 = k_t (1/m_i + 1/m_j + R_i^2/I_i +
  R_j^2/I_j)``, ``c = gamma_t (same sum)``, about 1.45 omega_0 for Table 1;
* rolling spring: ``w^2 = k_r (1/I_i + 1/I_j)``, ``c = gamma_r (1/I_i + 1/I_j)``;
* viscous rolling: ``c = eta_r (1/I_i + 1/I_j)`` (first-order decay, ``h c < 2``);
* twisting spring: ``w^2 = k_tw (1/I_i + 1/I_j)``, ``c = gamma_tw (1/I_i + 1/I_j)``.

A grain-wall contact has an infinite partner mass (the sums above lose the
partner's terms): with the grains' own coefficients its modes are softer than
the pair's, but a wall with a material of its own (stiffer, say) adds its
modes, named ``"... (wall k)"``, to the bound. A grain with many contacts is
stiffer than one contact: the bound is necessary, not sufficient, for dense
packings, which want ``dt`` well below it (``t_c / 50`` is a safe default).
"""
from __future__ import annotations

import math

from ..core.arguments import positive
from ..laws.registry import TwoBody, oscillator_bound
from .material import Effects, Material


def reduced_mass(material: Material, radius_i: float | None = None,
                 radius_j: float | None = None) -> float:
    """Reduced mass m* [kg] of two grains (default radius: material.radius)."""
    m_i = material.mass(radius_i)
    m_j = material.mass(radius_j)
    return m_i * m_j / (m_i + m_j)


def damping_ratio(material: Material, radius_i=None, radius_j=None) -> float:
    """zeta = gamma_n / (2 sqrt(m* k_n)) [-] of the linear normal oscillator."""
    m_star = reduced_mass(material, radius_i, radius_j)
    return material.gamma_n / (2.0 * math.sqrt(m_star * material.k_n))


def _pair(material: Material, radius_i, radius_j, speed) -> TwoBody:
    r_i = material.radius if radius_i is None else radius_i
    r_j = material.radius if radius_j is None else radius_j
    v = material.impact_speed if speed is None else positive("speed", speed)
    return TwoBody.of_grains(material, r_i, r_j, v)


def _wall_pair(material: Material, wall_material, radius, speed) -> TwoBody:
    r = material.radius if radius is None else radius
    v = material.impact_speed if speed is None else positive("speed", speed)
    return TwoBody.on_wall(material, r, wall_material, v)


def _closed_form(effects: Effects | None, what: str):
    law = (Effects() if effects is None else effects).law("normal")
    form = getattr(law, what)
    if form is None:
        raise ValueError(f"the {law.name!r} normal law has no closed-form {what.replace('_', ' ')}")
    return form


def contact_time(material: Material, radius_i=None, radius_j=None, *, effects: Effects | None = None,
                 speed: float | None = None) -> float:
    """Duration t_c [s] of a head-on collision of two grains under ``effects``'s normal law
    (default linear); ``speed`` [m/s]: the impact speed, for laws whose t_c depends on it
    (default ``material.impact_speed``)."""
    return _closed_form(effects, "contact_time")(_pair(material, radius_i, radius_j, speed))


def restitution(material: Material, radius_i=None, radius_j=None, *, effects: Effects | None = None,
                speed: float | None = None) -> float:
    """Normal coefficient of restitution e [-] of the literal normal law (no tensile clamp)."""
    return _closed_form(effects, "restitution")(_pair(material, radius_i, radius_j, speed))


def wall_contact_time(material: Material, wall_material: Material | None = None, *,
                      effects: Effects | None = None, speed: float | None = None,
                      radius: float | None = None) -> float:
    """Duration t_c [s] of a grain's normal impact on a wall (m* = m, R* = R) whose
    coefficients are ``wall_material``'s (default: the grains')."""
    return _closed_form(effects, "contact_time")(_wall_pair(material, wall_material, radius, speed))


def wall_restitution(material: Material, wall_material: Material | None = None, *,
                     effects: Effects | None = None, speed: float | None = None,
                     radius: float | None = None) -> float:
    """Restitution e [-] of the literal normal law of a grain against a wall."""
    return _closed_form(effects, "restitution")(_wall_pair(material, wall_material, radius, speed))


def _oscillator_bound(stiffness_rate: float, damping_rate: float) -> float:
    """Largest stable h for x'' + c x' + w^2 x = 0 under symplectic Euler."""
    return oscillator_bound(stiffness_rate, damping_rate)


def _contact_modes(pair: TwoBody, effects: Effects) -> dict:
    """Bounds [s] of one contact's modes, one per slot switched on that has a mode."""
    modes = {}
    for model in effects.laws():
        if model.stability is not None:
            modes[model.slot] = oscillator_bound(*model.stability(pair))
    return modes


def stability_modes(material: Material, effects: Effects, radius: float | None = None,
                    walls=()) -> dict:
    """Stability bound [s] of each two-body mode of the stiffest pair, and of the
    grain-wall contact of each wall material in ``walls``.

    ``radius`` is the smallest grain radius in the scene (default
    ``material.radius``). Only the modes of the effects switched on appear.
    """
    modes = _contact_modes(_pair(material, radius, radius, None), effects)
    for k, wall in enumerate(walls):
        for mode, bound in _contact_modes(_wall_pair(material, wall, radius, None), effects).items():
            modes[f"{mode}, grain on wall material {k}"] = bound
    return modes


def critical_dt(material: Material, effects: Effects | None = None, radius: float | None = None,
                walls=()) -> float:
    """The stability bound [s]: the smallest bound over the active modes (``walls``: the
    walls' own materials)."""
    effects = Effects() if effects is None else effects
    return min(stability_modes(material, effects, radius, walls).values())


def dt_fraction(material: Material, k: float, radius: float | None = None, *,
                effects: Effects | None = None) -> float:
    """``t_c / k`` [s]: a time step of 1/k of the contact time of the smallest pair (under
    ``effects``'s normal law, at ``material.impact_speed`` where t_c depends on it)."""
    k = positive("k", k)
    return contact_time(material, radius, radius, effects=effects) / k


def check_dt(dt: float, material: Material, effects: Effects, radius: float | None = None,
             walls=()) -> float:
    """Return ``dt`` if it is stable, else raise ``ValueError`` giving the bound."""
    dt = positive("dt", dt)
    modes = stability_modes(material, effects, radius, walls)
    mode, bound = min(modes.items(), key=lambda kv: kv[1])
    if dt >= bound:
        r = material.radius if radius is None else radius
        t_c = contact_time(material, r, r, effects=effects)
        raise ValueError(
            f"dt = {dt:.4g} s is past the stability bound {bound:.4g} s of symplectic Euler "
            f"(the {mode} mode, {effects.normal} normal law, grains of radius {r:.4g} m); "
            f"contact time t_c = {t_c:.4g} s, try dt = t_c/50 = {t_c / 50:.4g} s")
    return dt


def gamma_for_restitution(material: Material, restitution: float, radius: float | None = None) -> float:
    """gamma_n [kg/s] that gives the pair of grains the restitution ``e`` in (0, 1]:
    ``zeta = -ln e / sqrt(pi^2 + ln^2 e)``, ``gamma_n = 2 zeta sqrt(m* k_n)``."""
    e = positive("restitution", restitution)
    if e > 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {e}")
    log_e = math.log(e)
    zeta = -log_e / math.sqrt(math.pi**2 + log_e**2)
    return 2.0 * zeta * math.sqrt(reduced_mass(material, radius, radius) * material.k_n)


def settling_material(material: Material, restitution: float = 0.3) -> Material:
    """``material`` with strong normal and tangential damping (restitution ``e``), for
    bringing a fresh packing to rest quickly before the measured run."""
    import dataclasses

    gamma = gamma_for_restitution(material, restitution)
    return dataclasses.replace(material, gamma_n=max(gamma, material.gamma_n),
                               gamma_t=max(gamma, material.gamma_t))
