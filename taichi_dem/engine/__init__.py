"""The engine: ``Simulation`` (``simulation``), its build (``build``), the step kernels
(``step_kernels``: loads, then the integrator of ``integrator``) and their host launches
(``host_stepper``), the state a run continues from (``state_dict``) and the checks of a
start state (``startup_checks``).
"""
