"""Neighbour search (:mod:`.grid`), the contact pool (:mod:`.pool`) and the
contact response that combines the laws (:mod:`.response`)."""
