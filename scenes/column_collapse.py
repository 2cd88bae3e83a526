"""A granular column collapse: a column held by a gate settles, the gate swings up, the grains run out.

    python scenes/column_collapse.py        # the same run as `taichi-dem collapse`

A quasi-2-D channel 8 mm deep (floor, back wall and side walls: planes) holds a column
20 mm long against its back wall, closed by a gate (a two-triangle mesh wall). About 760
Table 1 grains (R = 1 mm +- 10 %) settle behind the gate into a column twice as tall as
it is long; then the gate swings up about its top edge at 30 rad/s, stops when
horizontal, and the grains run out along the floor for 0.5 s in all. Writes
renders/column_collapse/: frames, collapse.mp4 and collapse.gif (slow motion),
measures.csv (the deposit's front and top a frame), snapshots, checkpoints.
Every option: `taichi-dem collapse --help`.
"""
from taichi_dem.scenes import collapse

options = collapse.CollapseOptions(
    aspect=2.0,            # settled column height / its length
    column_width=0.020,    # length L0 of the column along the channel [m]
    depth=0.008,           # between the side walls [m]
    grain_radius=0.001,    # [m]; spread=0.1: radii in R (1 +- 0.1)
    settle=0.4,            # [s] behind the closed gate, strongly damped (not recorded)
    duration=0.5,          # [s] from the gate starting to open
    gate_speed=30.0,       # [rad/s] as the gate swings up (horizontal after 52 ms)
    fps=100.0,             # frames per simulated second
    movie_speed=0.2,       # the movie plays at a fifth of real time
)

if __name__ == "__main__":
    result = collapse.run(options)
    print(collapse.summary(result))
