"""Many simulations at once: parameter sweeps (and calibration) on Dask.

    taichi-dem sweep SPEC.toml --out DIR          # or: taichi_dem.sweep.run("SPEC.toml", "DIR")

A spec (:mod:`taichi_dem.sweep.spec`) names a scene, fixed options and a grid or a list
of points; every point runs as its own process on a Dask cluster (local by default, or
``--scheduler ADDRESS``) and appends its row to ``DIR/results.csv`` as it finishes. A
rerun skips the points done. Needs the ``sweep`` extra: ``pip install 'taichi_dem[sweep]'``.
"""
from .runner import describe, run
from .spec import Point, Spec, SpecError, load

__all__ = ["Point", "Spec", "SpecError", "describe", "load", "run"]
