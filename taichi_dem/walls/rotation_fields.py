"""Walls turning about an axis: the angle they have turned through, on the device.

A turning wall (a mesh wall, a plane with an axis) has a centre, a unit axis and an
angular velocity, and keeps the angle and step of its last speed change: ``k`` steps
after it, it has turned ``turn_angle + omega dt k``, counted the same way however the
run was cut into launches (resumed, re-sorted), so a step sees the same bits. The
angle's cosine and sine are computed here (``cos_sin``), not taken from the backend:
SPIR-V (Vulkan) has no f64 cos or sin, and the GPU path must follow the CPU's to the bit.
"""
import math

import numpy as np
import taichi as ti

from ..core import host_copies
from ..core.field_groups import FieldGroup

# pi/2 in two parts (Cody-Waite): k * PIO2_HI is exact for |k| < 2^20
PIO2_HI = 1.5707963267341256
PIO2_LO = 6.077100506506192e-11
# Taylor coefficients of cos and sin in r^2, to r^16 and r^17: error < 1e-17 for |r| <= pi/4
COS_TERMS = tuple((-1) ** k / math.factorial(2 * k) for k in range(9))
SIN_TERMS = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(9))


@ti.func
def cos_sin(t, real: ti.template()):
    """``(cos t, sin t)`` in precision ``real``, by range reduction to [-pi/4, pi/4] and Taylor
    series: the same arithmetic on every backend (SPIR-V, for Vulkan, has no f64 cos or
    sin, and the GPU path must follow the CPU's to the bit)."""
    k = ti.round(t / real(PIO2_HI + PIO2_LO))
    r = (t - k * real(PIO2_HI)) - k * real(PIO2_LO)
    r2 = r * r
    c = real(COS_TERMS[8])
    s = real(SIN_TERMS[8])
    for m in ti.static(range(7, -1, -1)):            # Horner
        c = c * r2 + real(COS_TERMS[m])
        s = s * r2 + real(SIN_TERMS[m])
    s *= r
    q = ti.cast(k, ti.i32) & 3                        # t = r + q pi/2 (mod 2 pi)
    cos_t, sin_t = c, s
    if q == 1:
        cos_t, sin_t = -s, c
    elif q == 2:
        cos_t, sin_t = -c, -s
    elif q == 3:
        cos_t, sin_t = s, -c
    return cos_t, sin_t


@ti.func
def rotate(v, axis, cos_t, sin_t):
    """``v`` turned by the angle (cos, sin) about unit ``axis`` (Rodrigues)."""
    return v * cos_t + axis.cross(v) * sin_t + axis * (axis.dot(v) * (1 - cos_t))


@ti.data_oriented
class Turning:
    """The motion of ``walls`` (each with ``center``, ``axis``; speeds and turns given to
    ``load``), one field tree per array: on Vulkan a host write to a struct with an i32
    member rounded its f64 members to f32."""

    def __init__(self, walls, real):
        self.walls = list(walls)
        self.n = len(self.walls)
        self.real = real
        self._dtype = np.float32 if real == ti.f32 else np.float64
        self._groups = []
        if self.n:
            def own(declare, dtype):
                group = FieldGroup()
                field = declare(group, dtype, (self.n,))
                group.finalize()
                self._groups.append(group)
                return field
            self.center = own(FieldGroup.vector, real)        # rotation centre, rel. to the origin [m]
            self.axis = own(FieldGroup.vector, real)          # unit axis
            self.omega = own(FieldGroup.scalar, real)         # angular velocity [rad/s]
            self.turn_angle = own(FieldGroup.scalar, real)    # angle at the last speed change [rad]
            self.since_turn = own(FieldGroup.scalar, ti.i32)  # steps from then to the launch start

    def load(self, origin, speeds, turns, step: int):
        """Write the motion: centres relative to ``origin``, speeds [rad/s], and per wall
        the (angle [rad], step) of its last speed change, the next launch starting at ``step``."""
        if self.n:
            host_copies.write([
                (self.center, (np.array([w.center for w in self.walls]) - np.asarray(origin)).astype(self._dtype)),
                (self.axis, np.array([w.axis for w in self.walls], dtype=self._dtype)),
                (self.omega, np.array(speeds, dtype=self._dtype)),
                (self.turn_angle, np.array([a for a, _ in turns], dtype=self._dtype)),
                (self.since_turn, np.array([step - since for _, since in turns], dtype=np.int32))])

    def destroy(self):
        for group in self._groups:
            group.destroy()

    @ti.func
    def launch_moved_on(self, steps):
        """At the end of a launch that ran ``steps`` steps: the next launch starts that much
        later (so the host writes the motion only when it changes, not after every launch)."""
        for w in ti.static(range(self.n)):
            self.since_turn[w] += steps

    @ti.func
    def turn(self, w: ti.template(), step, dt):
        """``(cos, sin)`` of wall ``w``'s angle ``step`` steps into the launch."""
        steps = ti.cast(self.since_turn[w] + step, self.real)
        return cos_sin(self.turn_angle[w] + self.omega[w] * dt * steps, self.real)

    @ti.func
    def turns(self, step, dt):
        """``(cos, sin)`` of every wall's angle ``step`` steps into the launch, as row ``w`` of
        an ``n x 2`` matrix (one row of zeros when there is no wall). The step drivers compute
        it once per step and hand it to every grain: it is the same for all of them, and its
        series (:func:`cos_sin`) would otherwise run for every grain twice a step. (The GPU
        path's parallel loops, one thread a grain, still evaluate it per thread.)"""
        table = ti.Matrix.zero(self.real, ti.static(max(self.n, 1)), 2)
        for w in ti.static(range(self.n)):
            cos_t, sin_t = self.turn(w, step, dt)
            table[w, 0] = cos_t
            table[w, 1] = sin_t
        return table

    @ti.func
    def to_mesh(self, w: ti.template(), r, cos_t, sin_t):
        """A point ``r`` (simulation frame) in wall ``w``'s own frame (turned back)."""
        return rotate(r - self.center[w], self.axis[w], cos_t, -sin_t)

    @ti.func
    def to_world(self, w: ti.template(), v, cos_t, sin_t):
        """A direction in wall ``w``'s own frame, in the simulation's frame."""
        return rotate(v, self.axis[w], cos_t, sin_t)
