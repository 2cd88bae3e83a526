"""Forces: the contact laws combined (``contact``), applied to grain pairs (``pair_loads``),
to grains on planes and drums (``wall_loads``) and on mesh walls (``mesh_loads``)."""
