"""The model: ``Material`` and ``Effects`` (``material``), the contact coefficients on the
device (``coefficients``), and the contact time, restitution and the stability bound of the
time step (``timestep``). The contact laws themselves are in :mod:`taichi_dem.laws`.
"""
