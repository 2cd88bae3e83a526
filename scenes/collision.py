"""Two grains collide head-on, and a grain strikes a wall obliquely: frames and closed forms.

    python scenes/collision.py                    # -> renders/collision/

Head-on (relative speed 0.2 m/s): restitution and contact time against
MODEL.md's closed form (literal eq. 1, no clamp). Oblique grain-wall impact at
80 degrees from the normal: the contact slides throughout (tan 80 > 3.5 mu
(1 + e)), so the tangential impulse is mu times the normal one: the grain
leaves with v_t - mu (1 + e) v_n and spin 2.5 mu (1 + e) v_n / R (e: wall
restitution). Only the effects needed are on: no gravity, no rolling resistance.
"""
import argparse
import math
import os
import sys

import numpy as np

import taichi_dem as td
from taichi_dem.analysis.collision import head_on, wall_impact, wall_restitution
from taichi_dem.io.atomic import write_png
from taichi_dem.render import DrumCamera, make_renderer

SPEED = 0.2           # impact speed [m/s]
ANGLE = 80.0          # oblique impact angle from the wall normal [deg]
K = 50                # dt = t_c / K


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default=os.path.join("renders", "collision"))
    p.add_argument("--frames", type=int, default=8, help="frames of the oblique impact, >= 0")
    p.add_argument("--renderer", default="auto")
    a = p.parse_args(argv)
    if a.frames < 0:
        sys.exit("collision: --frames must be >= 0")
    td.ensure_initialized()
    mat = td.Material()
    dt = td.contact_time(mat) / K
    fx = td.Effects(tangential=True, rolling=None, gravity=None, limit_damping=False)
    res = head_on(mat, fx, speed=SPEED, dt=dt)
    e0, tc0 = td.restitution(mat), td.contact_time(mat)
    print(f"head-on at {SPEED} m/s, dt = t_c/{K}:")
    print(f"  restitution  {res.restitution:.6f}  closed form {e0:.6f}  error {res.restitution / e0 - 1:+.2e}")
    print(f"  contact time {res.contact_time:.4e} s  closed form {tc0:.4e} s  error {res.contact_time / tc0 - 1:+.2e}")
    renderer = None
    if a.frames:
        os.makedirs(a.out, exist_ok=True)
        # look along +y at the impact point, the wall's normal up the image
        view = td.Drum(center=(0, 0, mat.radius), axis=(0, 1, 0), radius=4 * mat.radius, length=2 * mat.radius)
        camera = DrumCamera.along_axis(view, gravity=(0, 0, -1), width=400, height=300)
        renderer = make_renderer(a.renderer, camera, 2, origin=view.center)
    paths = []

    def frame(sim):
        if len(paths) >= a.frames:
            return
        snap = sim.snapshot()
        img = renderer.render(snap["position"], snap["radius"], [[0.9, 0.3, 0.2]])
        paths.append(os.path.join(a.out, f"oblique_{len(paths):03d}.png"))
        write_png(paths[-1], img)

    every = max(1, int(2.5 * math.pi * math.sqrt(mat.mass() / mat.k_n) / dt) // max(a.frames, 1))
    wall = wall_impact(mat, fx, SPEED, ANGLE, dt, frame_every=every if a.frames else 0,
                       on_frame=frame if a.frames else None)
    e_w = wall_restitution(mat)
    v_n, v_t = SPEED * math.cos(math.radians(ANGLE)), SPEED * math.sin(math.radians(ANGLE))
    spin0 = 2.5 * mat.mu * (1 + e_w) * v_n / mat.radius
    vt0 = v_t - mat.mu * (1 + e_w) * v_n
    print(f"oblique grain-wall impact at {ANGLE} deg (gross sliding):")
    print(f"  normal restitution {wall.normal_restitution:.6f}  closed form {e_w:.6f}")
    print(f"  tangential velocity {wall.tangential_velocity:.6f} m/s  closed form {vt0:.6f} m/s")
    print(f"  spin {wall.spin:.4f} rad/s  closed form 2.5 mu (1+e) v_n / R = {spin0:.4f} rad/s")
    if paths:
        print(f"frames: {os.path.dirname(paths[0])}")
    return {"head_on": res, "wall": wall, "spin_closed_form": spin0, "vt_closed_form": vt0,
            "restitution_wall": e_w, "frames": paths}


if __name__ == "__main__":
    main()
