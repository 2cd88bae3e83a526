"""Tangential force, eqs. (2)-(4): Cundall-Strack spring-dashpot with Coulomb cap.

``Effects(tangential=True)`` is the ``"linear"`` choice of the tangential slot; ``False``
switches the slot off. History: ``xi_t`` (vec3, m), the tangential spring elongation,
one per contact. The sign of eq. (4) is the corrected one of docs/model.md: the capped
force keeps the direction of the trial force.
"""
import taichi as ti

from .registry import Coefficient, History, SubModel, register


@ti.func
def turn_into_plane(history, d, d_per_d2):
    """Project ``history`` onto the plane normal to ``d``, keeping its length:
    ``history - (history . d) d / |d|^2``, rescaled, with ``d_per_d2 = d / |d|^2``.

    ``d`` need not be a unit vector: a grain pair passes its separation, so that the
    projection waits on one division, not on the square root and the division of the unit
    normal (``d = d_per_d2 = n`` for a unit ``n``). A history parallel to ``d`` (no in-plane
    part) becomes zero.
    """
    in_plane = history - history.dot(d) * d_per_d2
    new_sq = in_plane.norm_sqr()
    result = in_plane * 0
    if new_sq > 0:
        result = in_plane * ti.sqrt(history.norm_sqr() / new_sq)
    return result


@ti.func
def rotate_into_plane(history, n):
    """Project ``history`` onto the plane normal to unit ``n``, keeping its length."""
    return turn_into_plane(history, n, n)


@ti.func
def sliding_velocity(v_ij, v_n, n, spin_i, spin_j):
    """Eq. (2): ``v_t = v_ij - v_n n - (R_i omega_i x n + R_j omega_j x n)``.

    ``spin_i = R_i omega_i x n``; ``spin_j`` likewise, or zero for a wall whose
    velocity is already in ``v_ij``. The bracketed sum is commutative, so the
    partner's evaluation is the exact negative (Newton's third law to the bit).
    """
    return v_ij - v_n * n - (spin_i + spin_j)


@ti.func
def tangential_force(xi_t, v_t, n, f_n_abs, k_t, gamma_t, mu, dt):
    """Eqs. (3)-(4): force on grain i [N] and the updated spring ``xi_t`` [m].

    The history is first rotated into the current contact plane, then
    integrated (:func:`tangential_force_in_plane`)."""
    return tangential_force_in_plane(rotate_into_plane(xi_t, n), v_t, f_n_abs, k_t, gamma_t, mu, dt)


@ti.func
def tangential_force_in_plane(xi_t, v_t, f_n_abs, k_t, gamma_t, mu, dt):
    """Eqs. (3)-(4) for a history ``xi_t`` already in the contact plane: it is
    integrated (``xi_t += v_t dt``). While sliding (``|F_t*| > mu |F_n|``) the
    force is capped and the spring reset to ``-(F_t + gamma_t v_t) / k_t``.
    A zero trial force is never capped, so a zero force stays zero.
    A branch, not selects: the cap's square root and two divisions are then computed for
    the sliding contacts only. Most contacts of a dense bed stick, and that saves ~4 % of
    its step; in a flowing drum, where whether a contact slides changes from pair to pair in
    no order a CPU predicts, the branch costs ~1 % (docs/performance.md).
    """
    xi = xi_t + v_t * dt
    f_t = -k_t * xi - gamma_t * v_t
    trial_sq = f_t.norm_sqr()
    cap = mu * f_n_abs
    if trial_sq > cap * cap:
        f_t = f_t * (cap / ti.sqrt(trial_sq))
        if k_t > 0:
            xi = -(f_t + gamma_t * v_t) / k_t
    return f_t, xi


@ti.func
def response(xi_t, v_ij, v_n, n, spin_i, spin_j, f_n_abs, c):
    """The tangential slot's signature: eqs. (2)-(4) with the row's coefficients, for a
    history already turned into the contact plane (``contact_response`` does it)."""
    v_t = sliding_velocity(v_ij, v_n, n, spin_i, spin_j)
    return tangential_force_in_plane(xi_t, v_t, f_n_abs, c.k_t, c.gamma_t, c.mu, c.dt)


def _stability(pair):
    """Tangential spring coupled to rotation: ``w^2 = k_t (1/m_i + 1/m_j + R_i^2/I_i +
    R_j^2/I_j)``, ``c = gamma_t (same sum)``."""
    return pair.partner.k_t * pair.mobility, pair.partner.gamma_t * pair.mobility


LINEAR = register(SubModel(
    slot="tangential", name="linear", summary="Cundall-Strack spring-dashpot, Coulomb cap (eqs. 2-4)",
    coefficients=(
        Coefficient("k_t", "N m^-1", 6.00e3, "tangential spring stiffness"),
        Coefficient("gamma_t", "kg s^-1", 1.00e-3, "tangential dashpot coefficient"),
        Coefficient("mu", "-", 0.5, "Coulomb friction coefficient"),
    ),
    histories=(History("xi_t", 3, "m", -1.0),),
    response=response, stability=_stability))
OFF = register(SubModel(slot="tangential", name=None, summary="no tangential force"))
