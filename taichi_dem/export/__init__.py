"""Exports: a scene written for another code, with the same model and start.

``taichi-dem export lammps SCENE [scene options] --out DIR`` (:mod:`taichi_dem.export.lammps`):
an input deck and a data file for LAMMPS's ``pair_style granular``, to run the scene on an
MPI cluster. Each module has ``add_arguments(parser)``, ``run(args)`` and ``export(...)``.
"""
