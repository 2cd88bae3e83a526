"""The runtime and the fields: Taichi's initialisation and the CPUs it may use (``backend``,
``cpus``), field groups and their host copies (``field_groups``, ``host_copies``), the
particle state (``particles``), the periodic box (``periodic_box``), the CPU workers that step
together (``workers``), the grid-cell hash (``cell_hash``), the argument checks every
entry point shares (``arguments``) and a cheaper reading of the package's kernel sources by
Taichi's front end (``kernel_sources``). Imports nothing else of the package.
"""
