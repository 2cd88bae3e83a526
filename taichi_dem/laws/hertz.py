"""Hertz normal force with a viscoelastic dashpot (``Effects(normal="hertz")``).

    F_n = f_n n,   f_n = 4/3 E* a delta - gamma_hz a v_n,   a = sqrt(R* delta)

``a`` [m] is the Hertz contact radius, ``E*`` [Pa] the effective modulus,
``1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j`` (two grains of one material:
``E* = E / (2 (1 - nu^2))``; a grain on a wall with a material of its own mixes the
grains' E, nu with the wall's), and ``gamma_hz`` [Pa s = kg m^-1 s^-1] a dashpot per unit
contact radius: the damping grows with the contact like the stiffness
``dF/ddelta = 2 E* a`` does (LAMMPS's ``damping viscoelastic``; Kuwabara and Kono's form).
With ``limit_damping`` the force is clamped at zero, as the linear law's. History: none.

Closed forms of a head-on collision at normal speed v, undamped (``gamma_hz = 0``):
restitution 1, maximal overlap ``delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)`` and
contact time ``t_c = C (m*^2 / (R* E*^2 v))^(1/5)``, ``C = 2 (15/16)^(2/5) sqrt(pi)
Gamma(7/5) / Gamma(9/10) = 2.8683`` (the 2.87 of the literature). With ``gamma_hz > 0``
the restitution falls with the impact speed (``1 - e ~ v^(1/5)`` for weak damping) and has
no closed form here.

Stability: the tangent stiffness ``2 E* a`` grows with the overlap, so the bound of
:mod:`taichi_dem.model.timestep` linearises at the deepest overlap of a head-on impact at
``Material.impact_speed``: ``w^2 = 2 E* a_max / m*``, ``c = gamma_hz a_max / m*``, with
``a_max = sqrt(R* delta_max)``. Faster impacts than ``impact_speed`` want a smaller dt.
"""
import math

import taichi as ti

from .registry import Coefficient, SubModel, register

#: t_c / (m*^2 / (R* E*^2 v))^(1/5) of the undamped Hertz collision (2.8683).
CONTACT_TIME_FACTOR = (2.0 * (15.0 / 16.0) ** 0.4 * math.sqrt(math.pi)
                       * math.gamma(1.4) / math.gamma(0.9))


@ti.func
def hertz_normal_force(delta_n, v_n, r_star, e_star, gamma_hz, limit_damping: ti.template()):
    """Signed magnitude [N] of the Hertz normal force on grain i, along ``n``.

    Args:
        delta_n: overlap [m], > 0 in contact.
        v_n: normal relative velocity ``v_ij . n`` [m/s], < 0 approaching.
        r_star: effective radius R* [m].
        e_star: effective modulus E* [Pa].
        gamma_hz: dashpot per unit contact radius [kg m^-1 s^-1].
        limit_damping: compile-time flag; clamp at zero so the dashpot never pulls.
    """
    a = ti.sqrt(r_star * delta_n)
    f_n = 4 * e_star * a * delta_n / 3 - gamma_hz * a * v_n    # integer literals: no f32 constant
    if ti.static(limit_damping):
        f_n = ti.max(f_n, 0)
    return f_n


@ti.func
def response(delta, v_n, r_star, c, limit_damping: ti.template()):
    """The normal slot's signature: the row's E* (``e_star``) and ``gamma_hz``."""
    return hertz_normal_force(delta, v_n, r_star, c.e_star, c.gamma_hz, limit_damping)


def effective_modulus(grains, partner) -> float:
    """E* [Pa] of a contact between ``grains`` and ``partner`` (Materials):
    ``1 / ((1 - nu_i^2) / E_i + (1 - nu_j^2) / E_j)``."""
    return 1.0 / ((1.0 - grains.poisson_ratio**2) / grains.youngs_modulus
                  + (1.0 - partner.poisson_ratio**2) / partner.youngs_modulus)


def max_overlap(pair) -> float:
    """Deepest overlap [m] of an undamped head-on impact of ``pair`` at ``pair.speed``."""
    e_star = effective_modulus(pair.grains, pair.partner)
    return (15.0 * pair.m_star * pair.speed**2 / (16.0 * e_star * math.sqrt(pair.r_star))) ** 0.4


def _stability(pair):
    a_max = math.sqrt(pair.r_star * max_overlap(pair))
    e_star = effective_modulus(pair.grains, pair.partner)
    return 2.0 * e_star * a_max * pair.mass_rate, pair.partner.gamma_hz * a_max * pair.mass_rate


def _contact_time(pair) -> float:
    """Undamped contact time [s] at ``pair.speed`` (with ``gamma_hz > 0`` an estimate)."""
    e_star = effective_modulus(pair.grains, pair.partner)
    return CONTACT_TIME_FACTOR * (pair.m_star**2 / (pair.r_star * e_star**2 * pair.speed)) ** 0.2


def _restitution(pair) -> float:
    if pair.partner.gamma_hz > 0.0:
        raise ValueError("the damped Hertz law (gamma_hz > 0) has no closed-form restitution: "
                         "it depends on the impact speed; measure it (analysis.collision.head_on)")
    return 1.0


HERTZ = register(SubModel(
    slot="normal", name="hertz", summary="F_n = 4/3 E* a delta - gamma_hz a v_n, a = sqrt(R* delta)",
    coefficients=(
        Coefficient("youngs_modulus", "Pa", 1.0e8, "Young's modulus E of the grains (normal='hertz')",
                    positive=True),
        Coefficient("poisson_ratio", "-", 0.3, "Poisson's ratio nu (normal='hertz')", maximum=0.5),
        Coefficient("gamma_hz", "kg m^-1 s^-1", 0.0,
                    "Hertz dashpot per unit contact radius a = sqrt(R* delta) (normal='hertz')"),
        Coefficient("impact_speed", "m s^-1", 1.0,
                    "largest normal impact speed the Hertz stability bound and default dt are "
                    "sized for (normal='hertz'; not read by the kernels)", positive=True, device=False),
    ),
    response=response, stability=_stability, contact_time=_contact_time, restitution=_restitution,
    device=("e_star", "gamma_hz"),
    device_values=lambda grains, partner: (effective_modulus(grains, partner), partner.gamma_hz)))
