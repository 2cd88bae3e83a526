"""Contacts: the neighbour grid (``grid``, by a counting sort with the prefix sums of ``scan``),
the contact pool of candidate pairs with their histories (``pool``), each mesh wall's contact
list (``mesh_list``), the grains' order in memory (``grain_order``), and the list that holds
them together, rebuilt and grown (``neighbours``)."""
