"""The runtime and the fields: Taichi's initialisation and the CPUs it may use (``backend``,
``cpus``), field groups and their host copies (``field_groups``, ``host_copies``), the
particle state (``particles``), the periodic box (``periodic_box``), the CPU workers that step
together (``workers``), the grid-cell hash (``cell_hash``), the argument checks every
entry point shares (``arguments``) and Taichi's Python front end without two of its costs
(``taichi_frontend``). Imports nothing else of the package.
"""
