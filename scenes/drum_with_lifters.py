"""A drum with lifters (a rotary dryer or kiln), as a recipe to copy.

    python scenes/drum_with_lifters.py      # about the run of the options below on the CLI:
    taichi-dem drum --lifters 6 --lifter-height 0.006 --fill 0.2 --rpm 45 --out renders/drum_with_lifters

The drum is a triangle mesh: a 64-flat closed cylinder of radius 25 mm and
length 10 mm with six bars (flights) 6 mm high and 2 mm wide along its shell,
written to drum_with_lifters.stl and read back from it as a user's own STL would
be (`MeshWall.from_file`). 563 Table 1 grains (R = 1 mm) fill a fifth of it,
settle, and it turns at 45 rpm for 3 s: the bars lift grains out of the bed and
shower them across the drum. Writes renders/drum_with_lifters/: frames, drum.mp4,
drum.gif, flow.csv, snapshots, checkpoints.
"""
import os

from taichi_dem.walls.mesh_files import write_stl
from taichi_dem.walls.mesh_shapes import drum_with_lifters
from taichi_dem.scenes import drum

OUT = os.path.join("renders", "drum_with_lifters")
DRUM_RADIUS = 0.025      # [m]
LENGTH = 0.010           # [m], closed by the mesh's end caps
LIFTERS = 6              # bars along the shell
LIFTER_HEIGHT = 0.006    # how far each bar stands in from the shell [m]
LIFTER_WIDTH = 0.002     # [m]


def write_mesh(path):
    """The lifter drum as an STL file [m], its axis along y (the scene's drum axis)."""
    vertices, faces = drum_with_lifters(DRUM_RADIUS, LENGTH, segments=64, lifters=LIFTERS,
                                        lifter_height=LIFTER_HEIGHT, lifter_width=LIFTER_WIDTH,
                                        axis=drum.AXIS)
    write_stl(path, vertices, faces)
    return path


options = drum.DrumOptions(
    rpm=45.0,                          # drum speed [rev/min] (Froude number 0.057)
    fill=0.2,                          # of the drum volume
    drum_radius=DRUM_RADIUS,           # the cylinder the mesh lines (fill, camera, measures)
    length=LENGTH,
    mesh_file=os.path.join(OUT, "drum_with_lifters.stl"),
    settle=0.25,                       # [s], drum at rest
    duration=3.0,                      # [s] of rotation
    out=OUT,
)

if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    write_mesh(options.mesh_file)
    result = drum.run(options)
    print(drum.summary(result))
