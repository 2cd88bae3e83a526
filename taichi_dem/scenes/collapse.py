"""Granular column collapse: a column held by a gate settles, the gate swings up, the grains spread.

    from taichi_dem.scenes import collapse
    result = collapse.run(collapse.CollapseOptions(aspect=2.0))   # or: taichi-dem collapse --aspect 2

Recipe: a quasi-2-D channel (floor, back wall and two side walls ``depth`` apart,
all planes) holds a column ``column_width`` long against its back wall, closed by a
gate (a two-triangle mesh wall). The grains (Table 1, radii ``R (1 +- spread)``)
start on a loose, jittered lattice tall enough for a settled column of height
``aspect x column_width`` (at a packing fraction of 0.5, as in a channel a few grains
deep), and settle for ``settle`` seconds with strong damping (not recorded). Then Table 1's coefficients apply and the
gate swings up about its top edge at ``gate_speed`` until it is horizontal, where
it stops, and the grains run out along the floor for ``duration`` seconds in all.
Frames follow from the moment the gate starts to open, with a row of measures.csv
each: the front of the deposit (``runout_m``: where it ends, the grains that roll
on ahead of it left out) and its top (``height_m``). The summary gives the settled aspect ratio
``a = H0 / L0`` measured as the gate opens, the runout ``(L - L0) / L0`` and the final
height ``H / L0``: the numbers column-collapse experiments report against ``a``.
"""
from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from ..model import timestep
from ..core.backend import ARCHS, ensure_initialized, init
from .fill import radii
from ..model.material import Effects, Material
from ..walls.mesh_wall import MeshWall
from ..run.recorder import Recorder
from ..render import COLORINGS, RENDERERS, Camera, make_renderer
from ..run.scene_runner import SceneRunner, Stage, steps_per_frame
from ..engine.simulation import Simulation
from ..walls.plane_and_drum import PlaneWall
from .options import check_choices, finite_positive, option, require

GRAVITY = (0.0, 0.0, -9.81)    # m/s^2; -z is down; the grains run out along +x
PACKING = 0.5                  # settled packing fraction in a channel a few grains deep


@dataclasses.dataclass(frozen=True)
class CollapseOptions:
    """Everything the column-collapse scene can be asked for; the defaults are the documented case."""
    aspect: float = option(2.0, "settled column height / column_width, > 0")
    column_width: float = option(0.02, "length L0 of the column along the channel [m]")
    depth: float = option(0.008, "distance between the side walls [m], >= 2.5 grain diameters")
    grain_radius: float = option(Material().radius, "grain radius [m]")
    spread: float = option(0.1, "polydispersity: radii uniform in R (1 +- spread), in [0, 1)")
    settle: float = option(0.4, "settling time behind the closed gate [s], >= 0 (strong damping, not recorded)")
    duration: float = option(0.5, "time from the gate starting to open to the end [s], longer than the "
                                  "gate takes to open (pi/2 / gate_speed)")
    gate_speed: float = option(30.0, "angular velocity of the gate as it swings up [rad/s], > 0")
    fps: float = option(100.0, "frames per simulated second, > 0")
    movie_speed: float = option(0.2, "movie playback speed against simulated time, > 0 (0.2: slow motion)")
    dt_fraction: float = option(20.0, "time step dt = t_c / dt_fraction, > 0")
    rolling: str = option("sds", "rolling-resistance model", ("sds", "viscous", "none"))
    wall_mu: float | None = option(None, "friction of the floor, the walls and the gate; None: the grains' mu")
    coloring: str = option("initial", "what the grain colour shows (initial: the column's back and front "
                           "halves)", COLORINGS)
    renderer: str = option("auto", "auto: GGUI where Vulkan works, else the software renderer", RENDERERS)
    width: int = option(800, "frame width [pixels], >= 16")
    height: int = option(400, "frame height [pixels], >= 16")
    seed: int = option(0, "seed of the radii and of the start positions")
    out: str = option(os.path.join("renders", "column_collapse"), "output folder")
    frames: bool = option(True, "write a PNG per frame (off: measure only, no frames and no movie)")
    snapshots: bool = option(True, "write an NPZ and a VTK snapshot per frame")
    movie: bool = option(True, "write collapse.mp4 and collapse.gif at the end")
    checkpoint_every: int = option(10, "frames between checkpoints, >= 0 (0: none)")
    resume: bool = option(False, "continue the run in the output folder from its last checkpoint")
    arch: str | None = option(None, "Taichi architecture (default: $TAICHI_DEM_ARCH or cpu)", (None, *ARCHS))
    quiet: bool = option(False, "no progress bar")

    def __post_init__(self):
        check_choices(self)
        finite_positive(self, "aspect", "column_width", "depth", "grain_radius", "duration", "gate_speed", "fps",
                        "movie_speed", "dt_fraction")
        require(0 <= self.spread < 1, "spread", "in [0, 1)", self.spread)
        require(self.duration > self.opening_time, "duration",
                f"longer than the gate takes to open (pi/2 / gate_speed = {self.opening_time:.4g} s)", self.duration)
        require(math.isfinite(self.settle) and self.settle >= 0, "settle", "a finite number >= 0", self.settle)
        largest = 2 * self.grain_radius * (1 + self.spread)
        require(self.depth >= 2.5 * largest, "depth", f">= 2.5 largest grain diameters ({2.5 * largest:g} m)",
                self.depth)
        require(self.column_width >= 2.5 * largest, "column_width",
                f">= 2.5 largest grain diameters ({2.5 * largest:g} m)", self.column_width)
        require(self.wall_mu is None or (math.isfinite(self.wall_mu) and self.wall_mu >= 0), "wall_mu",
                "a finite number >= 0", self.wall_mu)
        require(self.checkpoint_every >= 0, "checkpoint_every", ">= 0", self.checkpoint_every)
        require(self.width >= 16, "width", "at least 16 pixels", self.width)
        require(self.height >= 16, "height", "at least 16 pixels", self.height)

    @property
    def gate_top(self) -> float:
        """Height of the gate's hinge [m]: above the settled column by 20 % and 4 grain radii."""
        return 1.2 * self.aspect * self.column_width + 4 * self.grain_radius

    @property
    def opening_time(self) -> float:
        """Time for the gate to swing up to horizontal [s]."""
        return 0.5 * math.pi / self.gate_speed


def lattice(o: CollapseOptions, r: np.ndarray) -> np.ndarray:
    """Centres [m] on a loose cubic lattice in the column, from the floor up (spacing 2.3
    largest radii), each shifted at random across the channel by up to 0.9 of its free room
    (seeded): grains stacked straight on each other would stand as a crystal."""
    s = 2.3 * float(r.max())
    nx = int((o.column_width - s) // s) + 1
    ny = int((o.depth - s) // s) + 1
    x0 = (o.column_width - (nx - 1) * s) / 2
    y0 = -(ny - 1) * s / 2
    k = np.arange(len(r))
    room = 0.9 * (s / 2 - r)[:, None]
    jitter = np.random.default_rng(o.seed).uniform(-1.0, 1.0, (len(r), 2)) * room
    return np.stack([x0 + s * (k % nx) + jitter[:, 0], y0 + s * ((k // nx) % ny) + jitter[:, 1],
                     s / 2 + s * (k // (nx * ny))], axis=1)


def grain_count(o: CollapseOptions) -> int:
    """Grains filling the column to ``aspect x column_width`` at packing fraction 0.5."""
    mean_volume = 4 / 3 * math.pi * o.grain_radius ** 3 * (1 + o.spread ** 2)   # E[R^3] for uniform radii
    return max(1, int(round(PACKING * o.aspect * o.column_width ** 2 * o.depth / mean_volume)))


def gate(o: CollapseOptions, material=None) -> MeshWall:
    """The gate: a rectangle across the channel at x = column_width, from just under the floor
    to its hinge at ``gate_top``; it turns about the hinge, its bottom edge swinging out (+x)."""
    x, y, lo, hi = o.column_width, o.depth / 2 + o.grain_radius, -o.grain_radius, o.gate_top
    vertices = np.array([[x, -y, lo], [x, y, lo], [x, y, hi], [x, -y, hi]])
    return MeshWall(vertices, np.array([[0, 1, 2], [0, 2, 3]]), center=(x, 0.0, hi), axis=(0.0, -1.0, 0.0),
                    material=material)


def build(o: CollapseOptions, material: Material | None = None):
    """The scene's recipe: ``(sim, material, gate index)``; the simulation starts with the
    strongly damped settling material, the gate closed."""
    mat = dataclasses.replace(material or Material(), radius=o.grain_radius)
    fx = Effects(tangential=True, rolling=None if o.rolling == "none" else o.rolling, gravity=GRAVITY)
    walls_mat = None if o.wall_mu is None else dataclasses.replace(mat, mu=o.wall_mu)
    r = radii(grain_count(o), o.grain_radius, o.spread, seed=o.seed)
    dt = timestep.dt_fraction(mat, o.dt_fraction, radius=float(r.min()))
    sim = Simulation(timestep.settling_material(mat), fx, dt=dt)
    for point, normal in (((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)),
                          ((0, -o.depth / 2, 0), (0, 1, 0)), ((0, o.depth / 2, 0), (0, -1, 0))):
        sim.add_wall(PlaneWall(point=point, normal=normal, material=walls_mat))
    gate_index = sim.add_wall(gate(o, walls_mat))
    sim.add_particles(lattice(o, r), radius=r)
    return sim, mat, gate_index


def stages(o: CollapseOptions, mat: Material, gate_index: int, dt: float) -> list:
    """Settle behind the gate; open it (Table 1's coefficients from here on); let it stop at
    horizontal and the grains run out, to ``duration`` rounded to whole frames."""
    def open_gate(sim):
        sim.set_material(mat)
        sim.set_drum_speed(gate_index, o.gate_speed)

    opening = int(round(o.opening_time / dt))
    recorded = int(round(o.duration * o.fps)) * steps_per_frame(o.fps, dt)
    return [Stage("settling", o.settle, frames=False),
            Stage("opening", steps=opening, start=open_gate),
            Stage("running out", steps=max(0, recorded - opening),
                  start=lambda sim: sim.set_drum_speed(gate_index, 0.0))]


def front(snap, sim=None) -> float:
    """The front of the deposit [m]: the far edge of the last grain before a gap along the
    channel wider than a grain diameter (grains rolling on ahead of the deposit left out)."""
    x, r = snap["position"][:, 0], snap["radius"]
    order = np.argsort(x)
    gaps = np.flatnonzero(np.diff(x[order]) > 2 * r.max())
    last = order[gaps[0]] if len(gaps) else order[-1]
    return float(x[last] + r[last])


def top(snap, sim=None) -> float:
    """The top of the deposit [m]: the highest grain edge above the floor."""
    return float(np.max(snap["position"][:, 2] + snap["radius"]))


def channel_lines(o: CollapseOptions) -> np.ndarray:
    """Segments (2, 2, 3) [m] to draw: the floor and the back wall, at the near side wall."""
    y, far = -o.depth / 2, o.column_width * (1 + 3 * o.aspect) + o.gate_top
    return np.array([[[0.0, y, 0.0], [far, y, 0.0]], [[0.0, y, 0.0], [0.0, y, o.gate_top]]])


def camera(o: CollapseOptions) -> Camera:
    """Looking across the channel (+y) at the column and the floor it runs out on."""
    reach = o.column_width * (1 + 3 * o.aspect)
    return Camera.framing((0.0, -o.depth / 2, 0.0), (max(reach, o.column_width + o.gate_top), o.depth / 2,
                                                     o.gate_top), view=(0, 1, 0), gravity=GRAVITY,
                          width=o.width, height=o.height, margin=1.05)


def run(o: CollapseOptions | None = None, material: Material | None = None) -> dict:
    """Run the scene with the grains' ``material`` (default: Table 1); return the paths written,
    the measures of each frame, the settled column and the deposit."""
    o = o or CollapseOptions()
    init(arch=o.arch) if o.arch else ensure_initialized()
    sim, mat, gate_index = build(o, material)
    runner = SceneRunner(sim, stages(o, mat, gate_index, sim.dt), o.out, fps=o.fps,
                         checkpoint_every=o.checkpoint_every, resume=o.resume, progress=not o.quiet,
                         label="collapse")
    sim = runner.sim
    cam = camera(o)
    renderer = make_renderer(o.renderer, cam, sim.n_particles, origin=cam.target) if o.frames else None
    x0 = runner.initial_position[:, 0]
    rec = Recorder(o.out, sim, renderer, o.coloring, initial_h=x0 - o.column_width / 2, npz=o.snapshots,
                   vtk=o.snapshots, measures={"runout_m": front, "height_m": top}, name="collapse",
                   lines=channel_lines(o))
    result = runner.run(rec)
    outputs = rec.finish(o.fps * o.movie_speed, movie=o.movie)
    first, last = rec.rows[0], rec.rows[-1]
    return dict(outputs, **result, rows=rec.rows, renderer=renderer.name if renderer else "none",
                render_seconds=rec.render_seconds, options=o,
                settled_aspect=first["height_m"] / o.column_width,
                runout=(last["runout_m"] - o.column_width) / o.column_width,
                final_height=last["height_m"] / o.column_width)


def summary(r: dict) -> str:
    """What a run did, in a few lines for the terminal."""
    lines = [f"{r['grains']} grains, {r['steps']} steps of {r['dt']:.3g} s, renderer: {r['renderer']}, "
             f"simulate {r['simulate_seconds']:.1f} s, render {r['render_seconds']:.1f} s",
             f"settled column: a = H0 / L0 = {r['settled_aspect']:.2f}",
             f"deposit after {r['rows'][-1]['time_s'] - r['rows'][0]['time_s']:.3f} s: runout (L - L0) / L0 = "
             f"{r['runout']:.2f}, height H / L0 = {r['final_height']:.2f}"]
    lines += [f"{key:>6}: {r[key]}" for key in ("frames", "mp4", "gif", "csv") if key in r]
    return "\n".join(lines)


#: The columns :func:`metrics` gives a sweep's results.csv.
METRICS = ("settled_aspect", "runout", "final_height", "grains", "steps")


def metrics(r: dict) -> dict:
    """The numbers a sweep records of a run: the settled aspect ratio, the normalised runout
    and final height."""
    return {key: r[key] for key in METRICS}
