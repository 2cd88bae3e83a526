"""Contact laws: pure ``ti.func``s, one module per slot (normal, tangential, rolling).

Each law takes the contact's kinematics, its coefficients and its history,
and returns the force or torque on grain ``i`` with the updated history. The
loops that call them live in :mod:`taichi_dem.forces`.
"""
