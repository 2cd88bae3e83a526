"""Contact laws: pure ``ti.func``s, one module per law family, each declaring itself.

Each law takes the contact's kinematics, its coefficients and its history,
and returns the force or torque on grain ``i`` with the updated history. The
loops that call them live in :mod:`taichi_dem.forces`. Each module also
:func:`~taichi_dem.laws.registry.register`-s a
:class:`~taichi_dem.laws.registry.SubModel` per choice it offers; importing this
package imports the built-in modules first (their order is ``Material``'s field
order), then every other module of the package, so a new law is one new file here.
"""
import importlib
import pkgutil

from . import registry
from . import normal, tangential, rolling, twisting  # noqa: F401  (built-ins, in this order)

for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    importlib.import_module(f"{__name__}.{_info.name}")
del _info
