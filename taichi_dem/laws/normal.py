"""Normal force, eq. (1): ``F_n = (k_n delta_n - gamma_n v_n) n``.

History: none.
"""
import taichi as ti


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
