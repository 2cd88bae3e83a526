"""The runtime and the fields: Taichi's initialisation and the CPUs it may use (``backend``,
``cpus``), field groups and their host copies (``field_groups``, ``host_copies``), the
particle state (``particles``), the periodic box (``periodic_box``), the CPU workers that step
together (``workers``), the grid-cell hash (``cell_hash``) and the argument checks every
entry point shares (``arguments``). Imports nothing else of the package.
"""
