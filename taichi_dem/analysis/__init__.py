"""Measurements on simulations: collisions, energies, flow numbers."""
