"""Two-grain collisions measured from a simulation, for comparison with closed forms.

The overlap is sampled every step; the contact start and end are the
zero crossings of the overlap, linearly interpolated between steps, so the
measured duration is not quantised to whole steps.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..model import timestep
from ..model.material import Effects, Material
from ..engine.simulation import Simulation


@dataclasses.dataclass(frozen=True)
class CollisionResult:
    """Outcome of a head-on collision.

    Attributes:
        restitution: -(normal relative velocity after) / (before) [-].
        contact_time: time between the overlap's zero crossings [s].
        max_overlap: largest overlap seen [m].
        velocity_after: (2, 3) grain velocities after the contact [m/s].
        steps: steps simulated.
    """

    restitution: float
    contact_time: float
    max_overlap: float
    velocity_after: np.ndarray
    steps: int


def _crossing(t0, d0, t1, d1):
    return t0 + (t1 - t0) * (0.0 - d0) / (d1 - d0)


def head_on_start(material: Material, speed: float, dt: float):
    """Positions [m] and velocities [m/s] (2, 3) of two grains about to collide head-on
    along x at relative speed ``speed``, 2.5 steps of ``dt`` [s] apart, centred on 0 (how
    :func:`head_on`, the LAMMPS export and the accuracy study start them)."""
    r, gap = material.radius, 2.5 * speed * dt
    position = np.array([[-r - gap / 2, 0.0, 0.0], [r + gap / 2, 0.0, 0.0]])
    velocity = np.array([[speed / 2, 0.0, 0.0], [-speed / 2, 0.0, 0.0]])
    return position, velocity


def head_on(material: Material | None = None, effects: Effects | None = None, speed: float = 0.2,
            dt: float | None = None, precision: str = "f64", origin=(0.0, 0.0, 0.0)) -> CollisionResult:
    """Collide two equal grains head-on at relative speed ``speed`` [m/s] along x.

    Gravity is switched off; ``dt`` defaults to ``t_c / 50`` (t_c of the effects' normal
    law; for Hertz at ``material.impact_speed``). The grains start a few steps apart,
    centred on ``origin``.
    """
    material = Material() if material is None else material
    effects = dataclasses.replace(Effects() if effects is None else effects, gravity=None)
    if dt is None:
        dt = timestep.dt_fraction(material, 50.0, effects=effects)
    t_c = timestep.contact_time(material, effects=effects, speed=speed)
    r = material.radius
    sim = Simulation(material, effects, dt=dt, precision=precision)
    position, velocity = head_on_start(material, speed, dt)
    sim.add_particles(np.asarray(origin, dtype=float) + position, velocity=velocity)
    times, overlaps = [], []
    max_steps = int(math.ceil(4.0 * t_c / dt)) + 10
    for _ in range(max_steps):
        snap = sim.snapshot()
        d = 2 * r - np.linalg.norm(snap["position"][0] - snap["position"][1])
        times.append(sim.time)
        overlaps.append(d)
        if len(overlaps) > 2 and overlaps[-2] > 0 >= d:
            break
        sim.step(1)
    else:
        raise RuntimeError("the grains did not separate within 4 contact times")
    d = np.array(overlaps)
    t = np.array(times)
    k0 = int(np.argmax(d > 0))
    k1 = len(d) - 1
    start = _crossing(t[k0 - 1], d[k0 - 1], t[k0], d[k0])
    end = _crossing(t[k1 - 1], d[k1 - 1], t[k1], d[k1])
    vel = sim.snapshot()["velocity"]
    rel_after = vel[0, 0] - vel[1, 0]
    return CollisionResult(restitution=-rel_after / speed, contact_time=end - start,
                           max_overlap=float(d.max()), velocity_after=vel, steps=sim.steps)


@dataclasses.dataclass(frozen=True)
class WallImpactResult:
    """Outcome of an oblique grain-wall impact (wall normal +z, approach in the x-z plane).

    Attributes:
        normal_restitution: -v_z after / v_z before [-].
        tangential_velocity: v_x after [m/s].
        spin: omega_y after [rad/s].
        steps: steps simulated.
    """

    normal_restitution: float
    tangential_velocity: float
    spin: float
    steps: int


def wall_impact_scene(material: Material | None = None, effects: Effects | None = None, speed: float = 0.2,
                      angle_deg: float = 80.0, dt: float | None = None, precision: str = "f64",
                      wall_material: Material | None = None):
    """The oblique impact of :func:`wall_impact`, set up: ``(sim, steps, v)``, the grain about
    to touch the plane z = 0 at velocity ``v`` [m/s], and the steps that see it leave."""
    material = Material() if material is None else material
    effects = dataclasses.replace(Effects(rolling=None) if effects is None else effects, gravity=None)
    if dt is None:
        dt = timestep.dt_fraction(material, 50.0, effects=effects)
    a = math.radians(angle_deg)
    v = speed * np.array([math.sin(a), 0.0, -math.cos(a)])
    sim = Simulation(material, effects, dt=dt, precision=precision)
    from ..walls.plane_and_drum import PlaneWall
    sim.add_wall(PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material=wall_material))
    r = material.radius
    sim.add_particles([[0.0, 0.0, r - 2.5 * dt * v[2]]], velocity=[v])
    if effects.normal == "linear":
        # the undamped duration, as always here (the step count of earlier runs)
        t_wall = math.pi * math.sqrt(material.mass() / (material if wall_material is None else wall_material).k_n)
    else:
        t_wall = timestep.wall_contact_time(material, wall_material, effects=effects,
                                            speed=speed * math.cos(a))
    return sim, int(math.ceil(2.5 * t_wall / dt)), v


def impact_outcome(sim, v) -> WallImpactResult:
    """What the grain of :func:`wall_impact_scene` left the wall with, after ``v``."""
    s = sim.snapshot()
    return WallImpactResult(normal_restitution=-s["velocity"][0, 2] / v[2],
                            tangential_velocity=s["velocity"][0, 0], spin=s["angular_velocity"][0, 1],
                            steps=sim.steps)


def wall_impact(material: Material | None = None, effects: Effects | None = None, speed: float = 0.2,
                angle_deg: float = 80.0, dt: float | None = None, precision: str = "f64",
                wall_material: Material | None = None) -> WallImpactResult:
    """A grain hits the plane z = 0 at ``speed`` [m/s], ``angle_deg`` from the normal, no spin.

    With gross sliding throughout the contact (``tan(angle) > 3.5 mu (1 + e)``)
    the closed forms are ``v_x = v_t - mu (1 + e) v_n`` and ``omega_y = 2.5 mu
    (1 + e) v_n / R``, with ``e`` the wall restitution (``m* = m``) and ``mu``
    the wall's (``wall_material``'s, when given: the plane's own material).
    """
    sim, steps, v = wall_impact_scene(material, effects, speed, angle_deg, dt, precision, wall_material)
    sim.step(steps)
    return impact_outcome(sim, v)


def wall_restitution(material: Material, wall_material: Material | None = None,
                     effects: Effects | None = None) -> float:
    """Restitution of the literal normal law of a grain of ``material`` against a wall
    (partner mass infinite: m* = m) whose coefficients are ``wall_material``'s (default: the
    grain's), under ``effects``'s normal law (default linear)."""
    return timestep.wall_restitution(material, wall_material, effects=effects)
