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

from .tangential import rotate_into_plane


@ti.func
def bending(omega_rel, n):
    """``omega_roll = omega_rel - (omega_rel . n) n`` [rad/s]: the part that rolls."""
    return omega_rel - omega_rel.dot(n) * n


@ti.func
def rolling_torque_sds(theta_r, omega_roll, n, f_n_abs, r_star, k_r, gamma_r, mu_r, dt):
    """Eqs. (5)-(6): torque on grain i [N m] and the updated ``theta_r`` [rad].

    ``theta_r`` is first turned into the current tangent plane (as ``xi_t``), then
    ``theta_r += omega_roll dt``; trial ``tau* = -k_r theta_r - gamma_r omega_roll``;
    capped at ``mu_r |F_n| R*``, with the spring reset while slipping.
    """
    theta = rotate_into_plane(theta_r, n) + omega_roll * dt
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
