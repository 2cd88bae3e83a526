"""Two grains collide head-on, and a grain strikes a wall obliquely: measured against closed forms.

    python scenes/collision.py              # the same run as `taichi-dem collision`

Frames of the oblique impact go to renders/collision/frames/ (and its numbers to measures.csv). Every option: `taichi-dem collision --help`.
"""
from taichi_dem.scenes import collision

options = collision.CollisionOptions(
    speed=0.2,             # impact speed [m/s]
    angle=80.0,            # oblique impact, degrees from the wall normal (80: slides throughout)
    dt_fraction=50.0,      # dt = t_c / 50
    frames=8,              # frames of the oblique impact
)

if __name__ == "__main__":
    print(collision.summary(collision.run(options)))
