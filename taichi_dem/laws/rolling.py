"""Rolling resistance, eqs. (5)-(6) (Iwashita-Oda type) and the viscous variant.

Both act on the bending part of the relative rotation only,
``omega_roll = omega_rel - (omega_rel . n) n`` (docs/model.md, "Rolling
resistance"): the twist about the normal is the twisting law's
(:mod:`taichi_dem.laws.twisting`). ``"sds"`` history: ``theta_r`` (vec3, rad),
the rolling spring angle, one per contact, kept in the tangent plane. The sign of
eq. (6) is the corrected one of docs/model.md. ``"viscous"``:
``tau_r = -eta_r omega_roll``, no history.
"""
import taichi as ti

from .registry import Coefficient, History, SubModel, register
from .tangential import rotate_into_plane


@ti.func
def bending(omega_rel, n):
    """``omega_roll = omega_rel - (omega_rel . n) n`` [rad/s]: the part that rolls."""
    return omega_rel - omega_rel.dot(n) * n


@ti.func
def rolling_torque_sds(theta_r, omega_roll, n, f_n_abs, r_star, k_r, gamma_r, mu_r, dt):
    """Eqs. (5)-(6): torque on grain i [N m] and the updated ``theta_r`` [rad].

    ``theta_r`` is first turned into the current tangent plane (as ``xi_t``), then
    integrated (:func:`rolling_torque_sds_in_plane`).
    """
    return rolling_torque_sds_in_plane(rotate_into_plane(theta_r, n), omega_roll, f_n_abs, r_star,
                                       k_r, gamma_r, mu_r, dt)


@ti.func
def rolling_torque_sds_in_plane(theta_r, omega_roll, f_n_abs, r_star, k_r, gamma_r, mu_r, dt):
    """Eqs. (5)-(6) for a ``theta_r`` already in the tangent plane: ``theta_r += omega_roll
    dt``; trial ``tau* = -k_r theta_r - gamma_r omega_roll``; capped at ``mu_r |F_n| R*``,
    with the spring reset while slipping.
    """
    theta = theta_r + omega_roll * dt
    tau = -k_r * theta - gamma_r * omega_roll
    trial_sq = tau.norm_sqr()
    cap = mu_r * f_n_abs * r_star
    if trial_sq > cap * cap:
        tau = tau * (cap / ti.sqrt(trial_sq))
        if k_r > 0:
            theta = -(tau + gamma_r * omega_roll) / k_r
    return tau, theta


@ti.func
def rolling_torque_viscous(omega_roll, eta_r):
    """Viscous rolling resistance: ``tau_r = -eta_r omega_roll`` [N m] on grain i."""
    return -eta_r * omega_roll


@ti.func
def response_viscous(theta_r, omega_rel, n, f_n_abs, r_star, c):
    """The rolling slot's signature for ``"viscous"`` (``theta_r`` passes through unused)."""
    return rolling_torque_viscous(bending(omega_rel, n), c.eta_r), theta_r


@ti.func
def response_sds(theta_r, omega_rel, n, f_n_abs, r_star, c):
    """The rolling slot's signature for ``"sds"``, eqs. (5)-(6) with the row's coefficients,
    for a ``theta_r`` already turned into the tangent plane (``contact_response`` does it)."""
    return rolling_torque_sds_in_plane(theta_r, bending(omega_rel, n), f_n_abs, r_star,
                                       c.k_r, c.gamma_r, c.mu_r, c.dt)


def _stability_sds(pair):
    """Rolling spring: ``w^2 = k_r (1/I_i + 1/I_j)``, ``c = gamma_r (1/I_i + 1/I_j)``."""
    return pair.partner.k_r * pair.spin_rate, pair.partner.gamma_r * pair.spin_rate


def _stability_viscous(pair):
    """A first-order decay, ``c = eta_r (1/I_i + 1/I_j)`` (``h c < 2``)."""
    return 0.0, pair.partner.eta_r * pair.spin_rate


# registered in this order so that Material keeps its field order (eta_r before k_r);
# Effects lists the choices as ("sds", "viscous", None) by putting its default first
VISCOUS = register(SubModel(
    slot="rolling", name="viscous", summary="tau_r = -eta_r omega_roll",
    coefficients=(Coefficient("eta_r", "N m s", 2.00e-8,
                              "viscous rolling-resistance coefficient (rolling='viscous')"),),
    response=response_viscous, stability=_stability_viscous))
SDS = register(SubModel(
    slot="rolling", name="sds", summary="spring-dashpot-slider, eqs. (5)-(6)",
    coefficients=(
        Coefficient("k_r", "N m rad^-1", 1.00e-6, "rolling spring stiffness (rolling='sds')"),
        Coefficient("gamma_r", "N m s rad^-1", 1.00e-8, "rolling dashpot coefficient (rolling='sds')"),
        Coefficient("mu_r", "-", 5.00e-2, "rolling friction coefficient (rolling='sds')"),
    ),
    histories=(History("theta_r", 3, "rad", -1.0),),
    response=response_sds, stability=_stability_sds))
OFF = register(SubModel(slot="rolling", name=None, summary="no rolling resistance"))
