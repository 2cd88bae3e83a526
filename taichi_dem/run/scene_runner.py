"""The scene runner: stages (settle, run, ...) -> frames, CSV, snapshots -> checkpoints, resume.

    import taichi_dem as td
    sim = td.Simulation(...); sim.add_wall(...); sim.add_particles(...)
    result = td.run_scene(sim, "renders/my_scene", duration=1.0, settle=0.2)

A run is a list of :class:`Stage`\\ s, stepped in order. A stage may begin with an action
(``start(sim)``: change the material, set a drum turning) and may be recorded. Consecutive
recorded stages make one recording: a frame as it begins, one every ``1 / fps`` simulated
seconds from there on (across the stage boundaries) and one as it ends. Each frame goes to
a recorder (:class:`taichi_dem.run.recorder.Recorder`: PNG, CSV row, NPZ/VTK snapshot).

Every ``checkpoint_every`` frame intervals (and at the end) the state is saved to
``checkpoint_<step>_<stages begun>_<frames>.npz`` and ``progress.json`` names it with the
frames written, the stages begun and the steps of each stage and between frames; a run started again with ``resume=True`` in the same folder continues from
there to the same frames, CSV and state, bit for bit. The scene script builds its
simulation as before; the runner replaces it by the saved one (``runner.sim``).
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import sys
import time
from typing import Callable

import numpy as np

from ..model import timestep
from ..core.backend import ensure_initialized
from ..io.atomic import atomic_path, write_text
from ..engine.simulation import Simulation


@dataclasses.dataclass(frozen=True)
class Stage:
    """One phase of a run: ``duration`` [s] (or exactly ``steps``) of stepping.

    ``start(sim)``: called once as the stage begins (not again on resume once it has);
    ``frames``: take frames during it (``False``: e.g. settling, not recorded)."""

    name: str
    duration: float | None = None
    steps: int | None = None
    frames: bool = True
    start: Callable | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"Stage name must be a non-empty string, got {self.name!r}")
        if (self.duration is None) == (self.steps is None):
            raise ValueError(f"stage {self.name!r}: give exactly one of duration [s] and steps")
        if self.duration is not None and not (isinstance(self.duration, (int, float)) and
                                              math.isfinite(self.duration) and self.duration >= 0):
            raise ValueError(f"stage {self.name!r}: duration must be a finite number >= 0 [s], "
                             f"got {self.duration!r}")
        if self.steps is not None and not (isinstance(self.steps, (int, np.integer)) and self.steps >= 0):
            raise ValueError(f"stage {self.name!r}: steps must be an integer >= 0, got {self.steps!r}")
        if self.start is not None and not callable(self.start):
            raise TypeError(f"stage {self.name!r}: start must be a function of the simulation or None")

    def step_count(self, dt: float) -> int:
        return int(self.steps) if self.steps is not None else int(round(self.duration / dt))


def steps_per_frame(fps: float, dt: float) -> int:
    """Steps between frames at ``fps`` frames per simulated second (at least 1)."""
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0 [1/s], got {fps!r}")
    return max(1, int(round(1.0 / (fps * dt))))


class SceneRunner:
    """Steps ``sim`` through ``stages``, writes ``out``'s frames and checkpoints, resumes.

    Args:
        sim: the scene's :class:`Simulation`, as built (with ``resume``: replaced by the
            checkpoint's, ``runner.sim``).
        stages: the :class:`Stage` list.
        out: output folder (made if missing).
        fps: frames per simulated second (a frame every ``round(1 / (fps dt))`` steps).
        checkpoint_every: frame intervals between checkpoints (0: none).
        resume: continue the run in ``out`` from its last checkpoint.
        progress: show a progress bar (tqdm) labelled ``label``.
    """

    def __init__(self, sim: Simulation, stages, out: str, fps: float = 25.0, checkpoint_every: int = 5,
                 resume: bool = False, progress: bool = True, label: str = "scene"):
        if not isinstance(sim, Simulation):
            raise TypeError(f"sim must be a taichi_dem.Simulation, got {type(sim).__name__}")
        self.stages = list(stages)
        if not self.stages or not all(isinstance(s, Stage) for s in self.stages):
            raise TypeError("stages must be a non-empty list of taichi_dem.Stage")
        steps_per_frame(fps, sim.dt)
        if not (isinstance(checkpoint_every, int) and checkpoint_every >= 0):
            raise ValueError(f"checkpoint_every must be an integer >= 0, got {checkpoint_every!r}")
        ensure_initialized()
        self.out, self.fps, self.checkpoint_every = out, fps, checkpoint_every
        self.progress, self.label = progress, label
        self.frames_done = 0          # frames taken so far
        self.stages_begun = 0         # stages whose start has run
        self.simulate_seconds = 0.0   # wall-clock time in sim.step
        plan = {"steps_per_frame": steps_per_frame(fps, sim.dt),
                "stage_steps": [s.step_count(sim.dt) for s in self.stages]}
        progress_file = os.path.join(out, "progress.json")
        if resume:
            if not os.path.exists(progress_file):
                raise ValueError(f"resume: no checkpoint in {out} (progress.json is missing)")
            saved = json.load(open(progress_file))
            missing = [k for k in ("checkpoint", "frames_done", "stages_begun", "first_step", *plan)
                       if k not in saved]
            if missing:
                raise ValueError(f"resume: {progress_file} lacks {', '.join(missing)} (written by another "
                                 f"version of taichi_dem?); run again without resume")
            for key, value in plan.items():
                if saved[key] != value:
                    raise ValueError(f"resume: the run in {out} had {key} = {saved[key]}, these options give "
                                     f"{value} (fps, dt and the stages must be the run's own)")
            self.sim = Simulation.load(os.path.join(out, saved["checkpoint"]))
            self.frames_done, self.stages_begun = saved["frames_done"], saved["stages_begun"]
            self.first_step = saved["first_step"]
            self.initial_position = np.load(os.path.join(out, "initial_position.npy"))
        else:
            self.sim = sim
            self.first_step = sim.steps
            os.makedirs(out, exist_ok=True)
            # a fresh run: an earlier run's progress and checkpoints in ``out`` are not its own
            for name in os.listdir(out):
                if name == "progress.json" or (name.startswith("checkpoint_") and name.endswith(".npz")):
                    os.remove(os.path.join(out, name))
            self.initial_position = sim.snapshot()["position"]
            with atomic_path(os.path.join(out, "initial_position.npy"), ".npy") as tmp:
                np.save(tmp, self.initial_position)
        self.plan = plan
        self.steps_per_frame = plan["steps_per_frame"]
        self.total_steps = sum(plan["stage_steps"])

    def run(self, recorder=None) -> dict:
        """Step every stage to its end; frames go to ``recorder`` (``None``: no frames).
        Returns the frames taken, the steps and the time spent stepping."""
        sim, spf = self.sim, self.steps_per_frame
        if recorder is not None and self.frames_done:
            recorder.resume(self.frames_done)
        bar = self._bar()
        end = origin = 0
        last = len(self.stages) - 1
        for i, stage in enumerate(self.stages):
            begin, end = end, end + stage.step_count(sim.dt)
            # a block of recorded stages takes a frame as it begins, one every spf steps
            # counted from there, and one as it ends
            opens = stage.frames and (i == 0 or not self.stages[i - 1].frames)
            closes = stage.frames and (i == last or not self.stages[i + 1].frames)
            origin = begin if opens else origin
            recording = recorder is not None and stage.frames
            if i >= self.stages_begun:
                if stage.start is not None:
                    stage.start(sim)
                self.stages_begun = i + 1
                if recording and opens:
                    self._frame(recorder)
                    self._checkpoint()
            while self._done() < end:
                since = self._done() - (origin if stage.frames else begin)
                n = min(spf - since % spf, end - self._done())
                t0 = time.perf_counter()
                sim.step(n)
                self.simulate_seconds += time.perf_counter() - t0
                since += n
                framed = recording and (since % spf == 0 or (closes and self._done() == end))
                if framed:
                    self._frame(recorder)
                intervals = self.frames_done if framed else -(-since // spf)
                due = self.checkpoint_every and (framed or not recording) and \
                    intervals % self.checkpoint_every == 0
                if due or self._done() == self.total_steps:
                    self._checkpoint()
                if bar is not None:
                    status = recorder.status(recorder.rows[-1]) if recording and recorder.rows else ""
                    bar.set_postfix_str(f"{stage.name}: frames {self.frames_done}" + (f", {status}" if status else "")
                                        if recording else stage.name)
                    bar.update(max(0.0, min(round(n * sim.dt, 6), bar.total - bar.n)))
        if bar is not None:
            bar.close()
        return {"frames_taken": self.frames_done, "steps": sim.steps, "dt": sim.dt, "grains": sim.n_particles,
                "simulate_seconds": self.simulate_seconds}

    def _done(self) -> int:
        return self.sim.steps - self.first_step

    def _frame(self, recorder):
        recorder.frame()
        self.frames_done += 1

    def _checkpoint(self):
        """The state file first, then progress.json naming it, then the older state file
        goes: an interruption anywhere leaves a pair that belongs together."""
        if not self.checkpoint_every:
            return
        # named by all that says what it holds: a save at the same step after a stage's start
        # (or a frame) must not overwrite the file progress.json names
        name = f"checkpoint_{self.sim.steps:010d}_{self.stages_begun:02d}_{self.frames_done:05d}.npz"
        self.sim.save(os.path.join(self.out, name))
        progress = os.path.join(self.out, "progress.json")
        old = json.load(open(progress))["checkpoint"] if os.path.exists(progress) else None
        write_text(progress, json.dumps({"checkpoint": name, "frames_done": self.frames_done,
                                         "stages_begun": self.stages_begun, "first_step": self.first_step,
                                         **self.plan}))
        if old and old != name:
            with contextlib.suppress(FileNotFoundError):
                os.remove(os.path.join(self.out, old))

    def _bar(self):
        if not self.progress:
            return None
        from tqdm import tqdm
        dt = self.sim.dt
        return tqdm(total=round(self.total_steps * dt, 6), initial=round(self._done() * dt, 6), unit="s sim",
                    desc=self.label, file=sys.stderr,
                    bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} s simulated "
                               "[{elapsed}<{remaining}] {postfix}")


def run_scene(sim: Simulation, out: str, duration: float, *, settle: float = 0.0, fps: float = 25.0,
              measures=None, frames: bool = True, snapshots: bool = True, movie: bool = True,
              movie_speed: float = 1.0, coloring: str = "speed", renderer: str = "auto", width: int = 800,
              height: int = 600, view=None, camera=None, checkpoint_every: int = 5, resume: bool = False,
              quiet: bool = False, name: str = "scene") -> dict:
    """Run a scene built by a script: settle, run, frames, CSV, snapshots, movie, checkpoints.

    Args:
        sim: the scene, walls and grains added, not yet stepped.
        out: output folder: ``frames/``, ``snapshots/``, ``measures.csv``, ``NAME.mp4``/``.gif``,
            ``progress.json`` and a checkpoint.
        duration: simulated time of the recorded run [s], rounded to whole frames.
        settle: seconds of strongly damped settling first (restitution 0.3,
            ``timestep.settling_material``; not recorded), then the scene's own material.
        fps: frames per simulated second; ``movie_speed``: playback speed against simulated time.
        measures: ``{column: f(snapshot, sim) -> number}`` added to each CSV row.
        frames / snapshots / movie: write PNG frames / NPZ and VTK snapshots / the movie.
        coloring, renderer, width, height: the pictures (``taichi_dem.render``).
        view: where the camera looks (default: :meth:`Camera.for_scene`'s, framing the grains as
            they start and the walls); ``camera``: one's own.
        checkpoint_every: frames between checkpoints (0: none); ``resume``: continue the run in
            ``out`` from its last checkpoint (build the scene the same way first).
        quiet: no progress bar; ``name``: the movie's name and the bar's label.

    Returns the paths written, the rows of measures.csv, the steps and the timings.
    """
    from .recorder import Recorder
    from ..render import Camera, make_renderer
    wall_start = time.perf_counter()
    ensure_initialized()
    for arg, value, least in (("duration", duration, "> 0"), ("settle", settle, ">= 0")):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or \
                (value <= 0 if least == "> 0" else value < 0):
            raise ValueError(f"{arg} must be a finite number {least} [s], got {value!r}")
    material = sim.material
    # the drum speed shown: the first wall built turning (the same on a resumed run)
    turning = next((k for k, omega in sorted(sim.drums.speeds.items()) if omega != 0.0), None)
    stages = [Stage("run", steps=max(1, int(round(duration * fps))) * steps_per_frame(fps, sim.dt),
                    start=(lambda s: s.set_material(material)) if settle else None)]
    if settle:
        stages.insert(0, Stage("settle", settle, frames=False,
                               start=lambda s: s.set_material(timestep.settling_material(material))))
    runner = SceneRunner(sim, stages, out, fps=fps, checkpoint_every=checkpoint_every, resume=resume,
                         progress=not quiet, label=name)
    sim = runner.sim
    pictures = None
    if frames:
        # framed on the grains as they started, so a resumed run's frames are the same
        camera = camera or Camera.for_scene(sim, view=view, width=width, height=height,
                                            grains=(runner.initial_position, sim.snapshot()["radius"]))
        pictures = make_renderer(renderer, camera, sim.n_particles, origin=camera.target)
    x0 = runner.initial_position[:, 0]
    rec = Recorder(out, sim, pictures, coloring, initial_h=x0 - x0.mean(), npz=snapshots,
                   vtk=snapshots, measures=measures, name=name, rpm_of=turning)
    result = runner.run(rec)
    t0 = time.perf_counter()
    outputs = rec.finish(fps * movie_speed, movie=movie)
    return dict(outputs, **result, rows=rec.rows, renderer=pictures.name if pictures else "none",
                wall_seconds=time.perf_counter() - wall_start, render_seconds=rec.render_seconds,
                output_seconds=rec.io_seconds + time.perf_counter() - t0)
