"""Twisting resistance (optional; the abstract has none): a spring-dashpot-slider about n.

History: ``theta_tw`` (scalar, rad), one per contact. With ``omega_tw =
omega_rel . n``: ``theta_tw += omega_tw dt``; trial ``M* = -k_tw theta_tw -
gamma_tw omega_tw``; capped at ``mu_tw |F_n|`` (``mu_tw`` is a length, as in
LAMMPS's ``twisting sds``) keeping the trial sign, the spring reset while
slipping. The torque is ``M n`` on grain i and ``-M n`` on j.

Defaults: Marshall's relations ``k_tw = k_t a^2 / 2``, ``gamma_tw = gamma_t a^2 / 2``,
``mu_tw = 2 mu a / 3`` (J. Comput. Phys. 228, 1541, 2009; LAMMPS's "twisting marshall")
for Table 1's k_t, gamma_t, mu at a contact radius a = R / 100 = 1e-5 m, the contact
radius sqrt(R* delta_n) of a Table 1 grain carrying the weight of ~20 grains.
"""
import taichi as ti

from .registry import Coefficient, History, SubModel, register

_A_TWIST = 1.0e-5     # contact radius a [m] of the defaults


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


@ti.func
def response(theta_tw, omega_rel, n, f_n_abs, c):
    """The twisting slot's signature, with the row's coefficients."""
    return twisting_torque_sds(theta_tw, omega_rel.dot(n), f_n_abs, c.k_tw, c.gamma_tw, c.mu_tw, c.dt)


def _stability(pair):
    """Twisting spring: ``w^2 = k_tw (1/I_i + 1/I_j)``, ``c = gamma_tw (1/I_i + 1/I_j)``."""
    return pair.partner.k_tw * pair.spin_rate, pair.partner.gamma_tw * pair.spin_rate


SDS = register(SubModel(
    slot="twisting", name="sds", summary="spring-dashpot-slider about n",
    coefficients=(
        Coefficient("k_tw", "N m rad^-1", 0.5 * 6.00e3 * _A_TWIST**2,       # 3.0e-7
                    "twisting spring stiffness (twisting='sds')"),
        Coefficient("gamma_tw", "N m s rad^-1", 0.5 * 1.00e-3 * _A_TWIST**2,  # 5.0e-14
                    "twisting dashpot coefficient (twisting='sds')"),
        Coefficient("mu_tw", "m", 2.0 / 3.0 * 0.5 * _A_TWIST,                # 3.33e-6
                    "twisting friction length: the torque is capped at mu_tw |F_n| (twisting='sds')"),
    ),
    histories=(History("theta_tw", 1, "rad", 1.0),),
    response=response, stability=_stability))
OFF = register(SubModel(slot="twisting", name=None, summary="no twisting resistance"))
