"""Contact time, restitution and the stability bound of symplectic Euler.

For the linear spring-dashpot pair (docs/model.md, "Time step"):
``m* = m_i m_j / (m_i + m_j)``, ``omega_0 = sqrt(k_n / m*)``,
``zeta = gamma_n / (2 sqrt(m* k_n))``, contact time
``t_c = pi / (omega_0 sqrt(1 - zeta^2))`` and restitution
``e = exp(-pi zeta / sqrt(1 - zeta^2))``.

Stability. Symplectic Euler on ``x'' + c x' + w^2 x = 0`` (velocity first,
then position with the new velocity) has the update matrix with trace
``2 - h c - h^2 w^2`` and determinant ``1 - h c``; the Jury conditions give
``h c < 2`` and ``h^2 w^2 + 2 h c < 4``, i.e.
``h < (sqrt(c^2 + 4 w^2) - c) / w^2`` (``2 / w`` undamped). The bound taken
is the smallest over the two-body modes of one contact between the two
smallest grains (the stiffest pair):

* normal: ``w^2 = k_n / m*``, ``c = gamma_n / m*``;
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

from ._validate import positive
from .material import Effects, Material


def reduced_mass(material: Material, radius_i: float | None = None,
                 radius_j: float | None = None) -> float:
    """Reduced mass m* [kg] of two grains (default radius: material.radius)."""
    m_i = material.mass(radius_i)
    m_j = material.mass(radius_j)
    return m_i * m_j / (m_i + m_j)


def damping_ratio(material: Material, radius_i=None, radius_j=None) -> float:
    """zeta = gamma_n / (2 sqrt(m* k_n)) [-] of the normal oscillator."""
    m_star = reduced_mass(material, radius_i, radius_j)
    return material.gamma_n / (2.0 * math.sqrt(m_star * material.k_n))


def contact_time(material: Material, radius_i=None, radius_j=None) -> float:
    """Duration t_c [s] of a linear spring-dashpot collision of two grains."""
    m_star = reduced_mass(material, radius_i, radius_j)
    zeta = damping_ratio(material, radius_i, radius_j)
    if zeta >= 1.0:
        raise ValueError(f"gamma_n gives an overdamped contact (zeta = {zeta:.3g} >= 1): "
                         "no contact time or restitution exists")
    omega_0 = math.sqrt(material.k_n / m_star)
    return math.pi / (omega_0 * math.sqrt(1.0 - zeta**2))


def restitution(material: Material, radius_i=None, radius_j=None) -> float:
    """Normal coefficient of restitution e [-] of the literal eq. (1)."""
    zeta = damping_ratio(material, radius_i, radius_j)
    if zeta >= 1.0:
        return 0.0
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))


def _oscillator_bound(stiffness_rate: float, damping_rate: float) -> float:
    """Largest stable h for x'' + c x' + w^2 x = 0 under symplectic Euler."""
    w2, c = stiffness_rate, damping_rate
    if w2 <= 0.0:
        return math.inf if c <= 0.0 else 2.0 / c
    return (math.sqrt(c * c + 4.0 * w2) - c) / w2


def _contact_modes(coef: Material, effects: Effects, m: float, inertia: float, r: float,
                   partners: float) -> dict:
    """Bounds [s] of one contact's modes with coefficients ``coef`` for grains of mass m,
    inertia I, radius r; ``partners`` = 2 for two such grains, 1 for a grain on a wall."""
    mass_rate, spin = partners / m, partners / inertia
    modes = {"normal": _oscillator_bound(coef.k_n * mass_rate, coef.gamma_n * mass_rate)}
    if effects.tangential:
        mobility = partners * (1.0 / m + r * r / inertia)
        modes["tangential"] = _oscillator_bound(coef.k_t * mobility, coef.gamma_t * mobility)
    if effects.rolling == "sds":
        modes["rolling"] = _oscillator_bound(coef.k_r * spin, coef.gamma_r * spin)
    elif effects.rolling == "viscous":
        modes["rolling"] = _oscillator_bound(0.0, coef.eta_r * spin)
    if effects.twisting == "sds":
        modes["twisting"] = _oscillator_bound(coef.k_tw * spin, coef.gamma_tw * spin)
    return modes


def stability_modes(material: Material, effects: Effects, radius: float | None = None,
                    walls=()) -> dict:
    """Stability bound [s] of each two-body mode of the stiffest pair, and of the
    grain-wall contact of each wall material in ``walls``.

    ``radius`` is the smallest grain radius in the scene (default
    ``material.radius``). Only the modes of the effects switched on appear.
    """
    r = material.radius if radius is None else radius
    m, inertia = material.mass(r), material.inertia(r)
    modes = _contact_modes(material, effects, m, inertia, r, 2.0)
    for k, wall in enumerate(walls):
        for mode, bound in _contact_modes(wall, effects, m, inertia, r, 1.0).items():
            modes[f"{mode}, grain on wall material {k}"] = bound
    return modes


def critical_dt(material: Material, effects: Effects | None = None, radius: float | None = None,
                walls=()) -> float:
    """The stability bound [s]: the smallest bound over the active modes (``walls``: the
    walls' own materials)."""
    effects = Effects() if effects is None else effects
    return min(stability_modes(material, effects, radius, walls).values())


def dt_fraction(material: Material, k: float, radius: float | None = None) -> float:
    """``t_c / k`` [s]: a time step of 1/k of the contact time of the smallest pair."""
    k = positive("k", k)
    return contact_time(material, radius, radius) / k


def check_dt(dt: float, material: Material, effects: Effects, radius: float | None = None,
             walls=()) -> float:
    """Return ``dt`` if it is stable, else raise ``ValueError`` giving the bound."""
    dt = positive("dt", dt)
    modes = stability_modes(material, effects, radius, walls)
    mode, bound = min(modes.items(), key=lambda kv: kv[1])
    if dt >= bound:
        r = material.radius if radius is None else radius
        raise ValueError(
            f"dt = {dt:.4g} s is past the stability bound {bound:.4g} s of symplectic Euler "
            f"(the {mode} mode, grains of radius {r:.4g} m); contact time t_c = "
            f"{contact_time(material, r, r):.4g} s, try dt = t_c/50 = "
            f"{contact_time(material, r, r) / 50:.4g} s")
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
