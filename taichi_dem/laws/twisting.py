"""Twisting resistance (optional; the abstract has none): a spring-dashpot-slider about n.

History: ``theta_tw`` (scalar, rad), one per contact. With ``omega_tw =
omega_rel . n``: ``theta_tw += omega_tw dt``; trial ``M* = -k_tw theta_tw -
gamma_tw omega_tw``; capped at ``mu_tw |F_n|`` (``mu_tw`` is a length, as in
LAMMPS's ``twisting sds``) keeping the trial sign, the spring reset while
slipping. The torque is ``M n`` on grain i and ``-M n`` on j.
"""
import taichi as ti


@ti.func
def twisting_torque_sds(theta_tw, omega_tw, f_n_abs, k_tw, gamma_tw, mu_tw, dt):
    """Twisting moment M [N m] about n on grain i, and the updated ``theta_tw`` [rad]."""
    theta = theta_tw + omega_tw * dt
    moment = -k_tw * theta - gamma_tw * omega_tw
    cap = mu_tw * f_n_abs
    if ti.abs(moment) > cap:
        moment = ti.math.sign(moment) * cap
        if k_tw > 0:
            theta = -(moment + gamma_tw * omega_tw) / k_tw
    return moment, theta
