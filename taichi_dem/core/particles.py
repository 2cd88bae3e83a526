"""Particle state: structure-of-arrays Taichi fields, with units.

All per-grain vectors have shape (N,) of 3-vectors in the simulation's
precision (f32 or f64); ``force`` and ``torque`` hold the contact and wall
loads of the last step (gravity is applied in the update, not stored).
"""
from __future__ import annotations

import math

import numpy as np
import taichi as ti

from . import host_copies
from .field_groups import FieldGroup


@ti.data_oriented
class ParticleState:
    """The changing arrays of N grains; ``real`` is ti.f32 or ti.f64."""

    # the fields that hold a grain's state between steps (position_at_build is set by each rebuild)
    FIELDS = ("position", "velocity", "angular_velocity", "angle", "radius", "inv_mass", "inv_inertia",
              "force", "torque")

    def __init__(self, group: FieldGroup, n: int, real):
        self.n = n
        self.real = real
        self.position = group.vector(real, (n,))          # r [m]
        self.velocity = group.vector(real, (n,))          # v [m/s]
        self.angular_velocity = group.vector(real, (n,))  # omega [rad/s]
        self.angle = group.vector(real, (n,))             # theta, integral of omega [rad]
        self.radius = group.scalar(real, (n,))            # R [m]
        self.inv_mass = group.scalar(real, (n,))          # 1/m [1/kg]
        self.inv_inertia = group.scalar(real, (n,))       # 1/I [1/(kg m^2)]
        self.force = group.vector(real, (n,))             # contact + wall force [N]
        self.torque = group.vector(real, (n,))            # contact + wall torque [N m]
        self.position_at_build = group.vector(real, (n,))  # r when the neighbour lists were built [m]

    def load(self, position, velocity, angular_velocity, angle, radius, density):
        """Copy numpy arrays (float64) into the fields; masses from density [kg/m^3]."""
        mass = 4.0 / 3.0 * math.pi * density * radius**3
        inertia = 0.4 * mass * radius**2
        dtype = np.float32 if self.real == ti.f32 else np.float64
        host_copies.write([(self.position, position.astype(dtype)), (self.velocity, velocity.astype(dtype)),
                        (self.angular_velocity, angular_velocity.astype(dtype)), (self.angle, angle.astype(dtype)),
                        (self.radius, radius.astype(dtype)), (self.inv_mass, (1.0 / mass).astype(dtype)),
                        (self.inv_inertia, (1.0 / inertia).astype(dtype))])

    def to_numpy(self) -> dict:
        """Float64 copies of the state arrays, keyed as in ``Simulation.snapshot``."""
        names = ("position", "velocity", "angular_velocity", "angle", "radius", "force", "torque")
        return {k: v[: self.n].astype(np.float64) for k, v in self.read(names).items()}

    def read(self, names) -> dict:
        """Copies of the fields ``names``, in their own element type."""
        return dict(zip(names, host_copies.read(getattr(self, name) for name in names)))

    def write(self, values: dict):
        """Each field named in ``values`` from its array."""
        host_copies.write((getattr(self, name), array) for name, array in values.items())
