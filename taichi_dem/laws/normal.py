"""Linear normal force, eq. (1): ``F_n = (k_n delta_n - gamma_n v_n) n`` (``normal="linear"``).

History: none. Closed forms (docs/model.md, "Time step"): with ``omega_0 = sqrt(k_n / m*)``
and ``zeta = gamma_n / (2 sqrt(m* k_n))``, ``t_c = pi / (omega_0 sqrt(1 - zeta^2))`` and
``e = exp(-pi zeta / sqrt(1 - zeta^2))`` (the literal eq. 1, without the tensile clamp).
"""
import math

import taichi as ti

from .registry import Coefficient, SubModel, register


@ti.func
def normal_force(delta_n, v_n, k_n, gamma_n, limit_damping: ti.template()):
    """Signed magnitude [N] of the normal force on grain i, along ``n``.

    Args:
        delta_n: overlap [m], > 0 in contact.
        v_n: normal relative velocity ``v_ij . n`` [m/s], < 0 approaching.
        k_n, gamma_n: spring [N/m] and dashpot [kg/s] coefficients.
        limit_damping: compile-time flag; clamp at zero so the dashpot never pulls.
    """
    f_n = k_n * delta_n - gamma_n * v_n
    if ti.static(limit_damping):
        f_n = ti.max(f_n, 0)
    return f_n


@ti.func
def response(delta, v_n, r_star, c, limit_damping: ti.template()):
    """The normal slot's signature: eq. (1) with the row's ``k_n``, ``gamma_n``."""
    return normal_force(delta, v_n, c.k_n, c.gamma_n, limit_damping)


def damping_ratio(pair) -> float:
    """``zeta = gamma_n / (2 sqrt(m* k_n))`` [-] of the contact ``pair``."""
    return pair.partner.gamma_n / (2.0 * math.sqrt(pair.m_star * pair.partner.k_n))


def _stability(pair):
    return pair.partner.k_n * pair.mass_rate, pair.partner.gamma_n * pair.mass_rate


def _contact_time(pair) -> float:
    zeta = damping_ratio(pair)
    if zeta >= 1.0:
        raise ValueError(f"gamma_n gives an overdamped contact (zeta = {zeta:.3g} >= 1): "
                         "no contact time or restitution exists")
    omega_0 = math.sqrt(pair.partner.k_n / pair.m_star)
    return math.pi / (omega_0 * math.sqrt(1.0 - zeta**2))


def _restitution(pair) -> float:
    zeta = damping_ratio(pair)
    if zeta >= 1.0:
        return 0.0
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))


LINEAR = register(SubModel(
    slot="normal", name="linear", summary="F_n = k_n delta - gamma_n v_n (eq. 1)",
    coefficients=(
        Coefficient("k_n", "N m^-1", 1.00e4, "normal spring stiffness (normal='linear')", positive=True),
        Coefficient("gamma_n", "kg s^-1", 1.00e-3, "normal dashpot coefficient (normal='linear')"),
    ),
    response=response, stability=_stability, contact_time=_contact_time, restitution=_restitution))
