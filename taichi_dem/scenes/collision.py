"""Two grains collide head-on, and a grain strikes a wall obliquely: frames and closed forms.

    from taichi_dem.scenes import collision
    result = collision.run(collision.CollisionOptions(frames=8))   # or: taichi-dem collision

Head-on: restitution and contact time against the closed forms of the literal
linear spring-dashpot (no clamp). Oblique grain-wall impact at ``angle`` degrees
from the normal: at 80 degrees the contact slides throughout (tan 80 > 3.5 mu (1 + e)),
so the tangential impulse is mu times the normal one and the grain leaves with
v_t - mu (1 + e) v_n and spin 2.5 mu (1 + e) v_n / R (e: wall restitution). Only the
effects needed are on: no gravity, no rolling resistance.
"""
from __future__ import annotations

import dataclasses
import math
import os

from ..analysis.collision import head_on, impact_outcome, wall_impact_scene, wall_restitution
from ..core.backend import ensure_initialized
from ..model.material import Effects, Material
from ..run.recorder import Recorder
from ..render import RENDERERS, Camera, make_renderer
from ..run.scene_runner import SceneRunner, Stage
from ..model.timestep import contact_time, restitution
from .options import check_choices, finite_positive, option, require


@dataclasses.dataclass(frozen=True)
class CollisionOptions:
    """The collision scene's options; the defaults are the documented case."""
    speed: float = option(0.2, "impact speed [m/s], > 0")
    angle: float = option(80.0, "oblique impact angle from the wall normal [deg], in [0, 90)")
    dt_fraction: float = option(50.0, "time step dt = t_c / dt_fraction, > 0")
    frames: int = option(8, "frames of the oblique impact to write, >= 0 (evenly spaced from first contact "
                            "until the grain has left)")
    renderer: str = option("auto", "auto: GGUI where Vulkan works, else the software renderer", RENDERERS)
    out: str = option(os.path.join("renders", "collision"), "output folder for the frames")

    def __post_init__(self):
        check_choices(self)
        finite_positive(self, "speed", "dt_fraction")
        require(0 <= self.angle < 90, "angle", "in [0, 90)", self.angle)
        require(self.frames >= 0, "frames", ">= 0", self.frames)


def run(o: CollisionOptions | None = None, material: Material | None = None) -> dict:
    """Run both impacts with the grains' ``material`` (default: Table 1); return the measured
    and closed-form numbers and the frame paths."""
    o = o or CollisionOptions()
    ensure_initialized()
    mat = material or Material()
    dt = contact_time(mat) / o.dt_fraction
    fx = Effects(tangential=True, rolling=None, gravity=None, limit_damping=False)
    res = head_on(mat, fx, speed=o.speed, dt=dt)
    sim, steps, v = wall_impact_scene(mat, fx, o.speed, o.angle, dt)
    paths = []
    if o.frames:
        # look along +y at the impact point, the wall's normal up the image
        r = mat.radius
        camera = Camera.framing((-4 * r, -r, -3 * r), (4 * r, r, 5 * r), view=(0, 1, 0), gravity=(0, 0, -1),
                                width=400, height=300)
        # o.frames frames, evenly spaced from the first contact to at least `steps` later (the
        # grain flies free by then: a few steps more do not change what it leaves with)
        every = max(1, math.ceil(steps / (o.frames - 1))) if o.frames > 1 else steps
        stages = ([Stage("oblique impact", steps=every * (o.frames - 1))] if o.frames > 1 else
                  [Stage("start", steps=0), Stage("oblique impact", steps=steps, frames=False)])
        runner = SceneRunner(sim, stages, o.out, fps=1.0 / (every * dt), checkpoint_every=0, progress=False,
                             label="collision")
        rec = Recorder(o.out, sim, make_renderer(o.renderer, camera, 1, origin=camera.target), "uniform",
                       npz=False, vtk=False, name="oblique")
        runner.run(rec)
        paths = rec.frames
    else:
        sim.step(steps)
    wall = impact_outcome(sim, v)
    e_w = wall_restitution(mat)
    v_n, v_t = o.speed * math.cos(math.radians(o.angle)), o.speed * math.sin(math.radians(o.angle))
    return {"options": o, "head_on": res, "wall": wall, "restitution": restitution(mat),
            "contact_time": contact_time(mat), "restitution_wall": e_w,
            "sliding": math.tan(math.radians(o.angle)) > 3.5 * mat.mu * (1 + e_w),
            "spin_closed_form": 2.5 * mat.mu * (1 + e_w) * v_n / mat.radius,
            "vt_closed_form": v_t - mat.mu * (1 + e_w) * v_n, "frames": paths}


def summary(r: dict) -> str:
    """The measured numbers beside their closed forms."""
    o, res, wall = r["options"], r["head_on"], r["wall"]
    e0, tc0 = r["restitution"], r["contact_time"]
    lines = [f"head-on at {o.speed} m/s, dt = t_c/{o.dt_fraction:g}:",
             f"  restitution  {res.restitution:.6f}  closed form {e0:.6f}  error {res.restitution / e0 - 1:+.2e}",
             f"  contact time {res.contact_time:.4e} s  closed form {tc0:.4e} s  "
             f"error {res.contact_time / tc0 - 1:+.2e}",
             f"oblique grain-wall impact at {o.angle:g} deg:",
             f"  normal restitution {wall.normal_restitution:.6f}  closed form {r['restitution_wall']:.6f}"]
    if r["sliding"]:
        lines += [f"  tangential velocity {wall.tangential_velocity:.6f} m/s  closed form "
                  f"{r['vt_closed_form']:.6f} m/s (gross sliding)",
                  f"  spin {wall.spin:.4f} rad/s  closed form 2.5 mu (1+e) v_n / R = {r['spin_closed_form']:.4f} rad/s"]
    else:
        lines += [f"  tangential velocity {wall.tangential_velocity:.6f} m/s, spin {wall.spin:.4f} rad/s "
                  f"(the contact sticks for part of the impact: no closed form)"]
    if r["frames"]:
        lines.append(f"frames: {os.path.dirname(r['frames'][0])}")
    return "\n".join(lines)


#: The columns :func:`metrics` gives a sweep's results.csv (the closed forms of the wall
#: impact's tangential velocity and spin only where the contact slides throughout).
METRICS = ("restitution", "restitution_closed_form", "contact_time_s", "contact_time_closed_form_s",
           "wall_restitution", "wall_restitution_closed_form", "wall_tangential_velocity_m_s", "wall_spin_rad_s",
           "wall_tangential_velocity_closed_form_m_s", "wall_spin_closed_form_rad_s")


def metrics(r: dict) -> dict:
    """The numbers a sweep records of a run: each measured value beside its closed form."""
    res, wall = r["head_on"], r["wall"]
    out = {"restitution": res.restitution, "restitution_closed_form": r["restitution"],
           "contact_time_s": res.contact_time, "contact_time_closed_form_s": r["contact_time"],
           "wall_restitution": wall.normal_restitution, "wall_restitution_closed_form": r["restitution_wall"],
           "wall_tangential_velocity_m_s": wall.tangential_velocity, "wall_spin_rad_s": wall.spin}
    if r["sliding"]:
        out.update(wall_tangential_velocity_closed_form_m_s=r["vt_closed_form"],
                   wall_spin_closed_form_rad_s=r["spin_closed_form"])
    return out
