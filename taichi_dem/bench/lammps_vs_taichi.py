"""taichi_dem against LAMMPS's pair_style granular, on one machine, in one run.

1. Physics first: a head-on collision of two Table 1 grains (literal eq. 1) in
   both codes; their restitutions must agree with each other and with the
   closed form before any timing is trusted.
2. Speed, per scene (``--scene bed|drum|both``), full model (normal + tangential +
   rolling sds, walls with the same laws, gravity), the same start, dt and skin
   (0.2 R) in both codes; LAMMPS with 1 and 2 MPI ranks and taichi_dem as it runs
   by default, alternating, median of the repeats. The ratios are taichi_dem /
   LAMMPS-2-ranks and taichi_dem / the faster LAMMPS, from the same run.

   * bed: the dense settled bed of the bed benchmark (N grains, a floor, periodic
     x and y), dt = t_c/50; ``--replicate NX NY`` tiles it over its footprint, as
     LAMMPS's ``replicate`` does, for a large bed that need not be settled (both codes
     read the same tiled start).
   * drum: the default drum (928 grains, R 25 mm, 33 % fill, 30 rpm) with a
     periodic axis 10 mm long and no end walls, settled with the scene's recipe and
     turned for FLOW_TIME s (cached): both codes start from its positions,
     velocities and spins (contact histories start empty in both), dt = t_c/20 as
     in the scene. LAMMPS's wall is a rotating ``region cylinder`` under
     ``fix wall/gran/region`` (lammps/drum.in).
3. Each scene's physics, else no ratio is reported: the bed's contacts per grain
   after the same number of steps must agree within 1 %; the flowing drum is
   chaotic, so its check compares averages over CHECK_TIME s of flow from the
   start state, taichi_dem's against the mean of LAMMPS's 1- and 2-rank runs:
   contacts per grain within DRUM_CONTACTS and the tilt of the centre of mass
   within DRUM_TILT_DEG, 3 standard deviations of what chaos alone gives (LAMMPS
   1 against 2 ranks, which differ only in the order of the sums, shows it too).
   And no ratio when LAMMPS's 2 ranks hold unequal shares of the grains.

Needs Debian's ``lammps`` package (``apt-get install -y lammps``; ``lmp`` on PATH).

    taichi-dem bench lammps --n 10000 --repeats 7
    taichi-dem bench lammps --scene bed --n 10000 --replicate 4 5    # 200 000 grains
    taichi-dem bench lammps --scene drum --repeats 5
"""
import dataclasses
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

import numpy as np

import taichi_dem as td
from ..analysis.collision import head_on
from ..analysis.collision import head_on_start
from ..export.granular_model import drum_box, model_vars, write_data
from ..scenes import drum as drum_scene

from . import cache_dir, dense_bed
from ..core import pinning
from ..core.arguments import positive_int

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "lammps")
FULL = dense_bed.EFFECT_SETS["full (+ rolling sds)"]
SCENES = {"bed": ("bed",), "drum": ("drum",), "both": ("bed", "drum")}


# How mpirun places LAMMPS's ranks: one to a core, as Open MPI does by default for 2 ranks (the
# default drum ran 1.11x as fast bound as not, the bed 1.02x: 6 alternating runs of each). Where
# binding fails (a machine that cannot bind), the ranks run free, and the page says so.
MPI_BINDING = ["core"]


def mpirun(ranks):
    return ["mpirun", "--allow-run-as-root", "--oversubscribe", "--bind-to", MPI_BINDING[0], "-np", str(ranks)]


def run_lammps(deck, variables, ranks, workdir):
    cmd = ["lmp", "-in", os.path.join(HERE, deck), "-log", "none"]
    for k, v in variables.items():
        cmd += ["-var", k, str(v)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run((mpirun(ranks) if ranks > 1 else []) + cmd, cwd=workdir, capture_output=True,
                         text=True, env=env)
    if out.returncode != 0 and ranks > 1 and MPI_BINDING[0] != "none":
        MPI_BINDING[0] = "none"
        print(f"(mpirun could not bind the ranks to cores; they run unbound: {out.stderr.strip()[-200:]})")
        return run_lammps(deck, variables, ranks, workdir)
    if out.returncode != 0:
        raise RuntimeError(f"lammps failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    return out.stdout


def lammps_collision(mat, speed, dt, workdir):
    position, velocity = head_on_start(mat, speed, dt)
    t_c = td.contact_time(mat)
    variables = dict(model_vars(mat, dt, 2e-4), xa=position[0, 0], xb=position[1, 0], va=velocity[0, 0],
                     vb=velocity[1, 0], d=2 * mat.radius, rho=mat.density, steps=int(3 * t_c / dt))
    text = run_lammps("collision.in", variables, 1, workdir)
    v1, v2 = map(float, re.search(r"VELOCITIES (\S+) (\S+)", text).groups())
    return -(v1 - v2) / speed


MAX_IMBALANCE = 1.2   # the most grains one rank may hold, against the mean, for a ratio to be printed


def rank_balance(text: str) -> float:
    """max / mean grains per rank of the last run, from LAMMPS's ``Nlocal: ave max min`` line."""
    ave, most, _ = map(float, re.findall(r"^Nlocal:\s+(\S+) ave\s+(\S+) max\s+(\S+) min", text, re.M)[-1])
    return most / ave


def thermo_rows(text: str) -> list:
    """The thermo rows of the last run (numbers, one list per printed step)."""
    block = re.findall(r"^\s*Step .*?\n(.*?)^Loop time", text, re.M | re.S)[-1]
    number = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")
    return [[float(x) for x in line.split()] for line in block.splitlines()
            if line.split() and all(number.match(x) for x in line.split())]   # not a WARNING line


def lammps_rate(text: str) -> float:
    """Particle-steps/s of the last run, from LAMMPS's ``Loop time`` line."""
    seconds, _, steps, atoms = re.findall(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms",
                                          text)[-1]
    return int(atoms) * int(steps) / float(seconds)


def taichi_label(sim) -> str:
    workers = sim._team.workers
    pinned = ", one a CPU" if workers > 1 and pinning.pinned_cpus else ""
    return f"taichi_dem {td.core.backend.cpu_threads()} threads, {workers} worker{'s' if workers > 1 else ''}{pinned}"


def alternate(lammps, sim, steps, repeats):
    """Rates [particle-steps/s] of LAMMPS on 1 and 2 ranks and of ``sim``, timed in turn in
    each repeat, and the max / mean grains per rank of each 2-rank run. ``lammps(ranks)``
    runs one timed LAMMPS run and returns its output."""
    rates = {"lammps 1 rank": [], "lammps 2 ranks": []}
    balance = []
    for _ in range(250):    # the first rebuild within a step compiles (~0.5 s): not in a timing
        if sim.rebuilds > 1:
            break
        sim.step(20)
    dense_bed.warm_up(sim, 20)    # and the first re-sort
    for _ in range(repeats):
        for ranks in (1, 2):
            text = lammps(ranks)
            rates[f"lammps {ranks} rank{'s' if ranks > 1 else ''}"].append(lammps_rate(text))
            if ranks == 2:
                balance.append(rank_balance(text))
        rate, _ = dense_bed.particle_steps_per_second(sim, steps, 1, warmup=0)
        rates.setdefault(taichi_label(sim), []).append(rate)
    return rates, balance


def verdict(rates, balance, disagreement):
    """Print the rate table, then the ratio, or why there is none; False when refused."""
    print("| code | particle-steps/s | all repeats |")
    print("|---|---|---|")
    med = {k: statistics.median(v) for k, v in rates.items()}
    for k, v in rates.items():
        print(f"| {k} | {med[k]:.3e} | {', '.join(f'{x:.2e}' for x in v)} |")
    worst = max(balance)
    print(f"\nLAMMPS grains per rank, max / mean: {worst:.3f} at worst over the 2-rank runs "
          f"(mpirun --bind-to {MPI_BINDING[0]})")
    if worst > MAX_IMBALANCE:
        print(f"LAMMPS's 2 ranks are unbalanced (max / mean grains {worst:.2f} > {MAX_IMBALANCE}): "
              "the ratio is not reported")
        return False
    if disagreement:
        print(f"{disagreement}: the ratio is not reported")
        return False
    taichi = med[list(rates)[-1]]
    best = max(med["lammps 1 rank"], med["lammps 2 ranks"])
    print(f"\nratio taichi_dem / LAMMPS 2 ranks: {taichi / med['lammps 2 ranks']:.2f}; "
          f"/ LAMMPS's best: {taichi / best:.2f}")
    return True


def run_bed(args, mat, work):
    dt = td.dt_fraction(mat, 50)
    skin = 0.2 * mat.radius
    pos, (side_x, side_y) = dense_bed.replicated_bed(args.n, mat, args.replicate)
    n = len(pos)
    data = os.path.join(work, "bed.data")
    write_data(data, ((0.0, side_x), (0.0, side_y), (0.0, 2.0 * pos[:, 2].max() + 0.01)), pos,
               np.full(n, mat.radius), mat.density)
    steps = args.steps or max(100, int(3e6 / n))
    variables = dict(model_vars(mat, dt, skin), data=data, steps=steps)
    z = {}

    def lammps(ranks):
        text = run_lammps("bed.in", variables, ranks, work)
        z[ranks] = thermo_rows(text)[-1][2]
        return text

    sim = dense_bed.make_sim(pos, mat, FULL, skin=skin, box=(side_x, side_y))
    rates, balance = alternate(lammps, sim, steps, args.repeats)
    print(f"taichi_dem memory: {sim.pool.bytes_per_grain() + grain_bytes(sim)} bytes per grain "
          f"(contact pool {sim.pool.bytes_per_grain()})")
    sim.destroy()
    # the bed's physics: contacts per grain after the same 20 + steps steps from rest
    fresh = dense_bed.make_sim(pos, mat, FULL, skin=skin, box=(side_x, side_y))
    fresh.step(20 + steps)
    z_td = 2 * fresh.touching_pairs() / n
    fresh.destroy()
    copies = "" if tuple(args.replicate) == (1, 1) else f" ({args.n} settled, replicated {args.replicate[0]} x {args.replicate[1]})"
    print(f"\nbed: N = {n}{copies}, {steps} steps a repeat, median of {args.repeats}; contacts/grain after "
          f"{20 + steps} steps: LAMMPS {z[1]:.4f} (1 rank), {z[2]:.4f} (2 ranks), taichi_dem {z_td:.4f}\n")
    return verdict(rates, balance, abs(z_td / z[1] - 1) > 0.01 and
                   "the codes disagree on the bed's contacts (> 1 %)")


# ------------------------------------------------------------------ the flowing drum
DRUM = drum_scene.DrumOptions(periodic=True)   # the default drum, periodic axis, no end walls
FLOW_TIME = 1.0       # s turned at the scene's speed, after its settling, before the start state
CHECK_TIME = 0.2      # s of flow the physics check averages over
SAMPLE = 1000         # steps between the check's samples
# How far chaos alone moves the check's averages: 4 runs of each code from the start state,
# every grain moved by ~1e-9 m, gave a standard deviation of one run's average of 0.038
# contacts per grain (1.9 %) and 0.33 deg of tilt, alike in both codes (over 0.5 s of flow
# it grows, to 2.7 % and 0.65 deg: the check stays short); the two codes' means differed by
# 1.6 % and 0.23 deg. The tolerances are 3 standard deviations of (taichi_dem's run - the
# mean of LAMMPS's two). Against the mean of LAMMPS's 4 runs, LAMMPS with the wall at rest
# moved the averages by +62 % and -3.9 deg, mu = 0.4 for 0.5 by +5.4 % and -2.1 deg (caught
# by the tilt), a wall rolling spring 1000 x too soft by -3.5 % and -1.2 deg (missed here;
# the one-grain test of tests/test_bench.py catches it).
DRUM_CONTACTS = 0.07  # the most the mean contacts per grain may differ, relative
DRUM_TILT_DEG = 1.2   # the most the mean tilt of the centre of mass may differ [deg]


def flowing_drum() -> dict:
    """Position, velocity, angular_velocity and radius of every grain of ``DRUM`` after
    the scene's settling and FLOW_TIME s at its speed (cached)."""
    path = os.path.join(cache_dir(), f"drum_periodic_flowing_{FLOW_TIME:g}s.npz")
    if os.path.exists(path):
        return dict(np.load(path))
    sim, mat, k, _ = drum_scene.build(DRUM)
    sim.step(round(DRUM.settle / sim.dt))
    sim.set_material(mat)
    sim.set_drum_speed(k, DRUM.angular_velocity)
    sim.step(round(FLOW_TIME / sim.dt))
    snap = sim.snapshot()
    state = {q: snap[q] for q in ("position", "velocity", "angular_velocity", "radius")}
    np.savez(path + ".tmp.npz", **state)
    os.replace(path + ".tmp.npz", path)
    return state


def drum_dt(mat, state):
    return td.dt_fraction(mat, DRUM.dt_fraction, radius=float(state["radius"].min()))


def drum_sim(state, mat, skin=None):
    """taichi_dem's drum of the comparison, turning at DRUM's speed, from ``state``."""
    sim = td.Simulation(mat, dataclasses.replace(FULL, gravity=drum_scene.GRAVITY), dt=drum_dt(mat, state),
                        skin=skin, periodic={"y": (-DRUM.length / 2, DRUM.length / 2)})
    sim.add_wall(td.Drum(center=(0.0, 0.0, 0.0), axis=drum_scene.AXIS, radius=DRUM.drum_radius,
                         length=DRUM.length, angular_velocity=DRUM.angular_velocity, end_walls=False))
    sim.add_particles(state["position"], velocity=state["velocity"],
                      angular_velocity=state["angular_velocity"], radius=state["radius"])
    return sim


def write_drum_data(path, state, density):
    write_data(path, drum_box(DRUM.drum_radius, DRUM.length, periodic=True), state["position"],
               state["radius"], density, state["velocity"], state["angular_velocity"])


def drum_vars(mat, dt, skin, data, steps, every):
    return dict(model_vars(mat, dt, skin), data=data, steps=steps, every=every,
                omega=DRUM.angular_velocity, rdrum=DRUM.drum_radius)


def taichi_rows(sim, steps):
    """Rows like drum.in's thermo (step, grains, contacts per grain, x and z of the centre
    of mass) of ``sim`` at each of ``steps``, stepping it there."""
    rows = []
    for s in steps:
        if s > sim.steps:
            sim.step(int(s) - sim.steps)
        snap = sim.snapshot()
        w = snap["radius"] ** 3
        x, z = (snap["position"][:, [0, 2]] * w[:, None]).sum(axis=0) / w.sum()
        rows.append([sim.steps, sim.n_particles, 2 * sim.touching_pairs() / sim.n_particles, x, z])
    return rows


def drum_observables(rows):
    """(mean contacts per grain, mean tilt [deg] of the centre of mass: its angle from below
    the axis, towards -x, the side a drum turning about +y lifts) over rows (step, grains,
    contacts per grain, x_com, z_com), the first (20 steps from the start) left out."""
    rows = np.asarray(rows)[1:]
    return float(rows[:, 2].mean()), float(np.degrees(np.arctan2(-rows[:, 3], -rows[:, 4])).mean())


def drum_disagreement(taichi, lammps):
    """Why the drum's observables (contacts, tilt) of the two codes disagree, or ''."""
    if abs(taichi[0] / lammps[0] - 1) > DRUM_CONTACTS:
        return f"the codes disagree on the drum's mean contacts per grain (> {100 * DRUM_CONTACTS:g} %)"
    if abs(taichi[1] - lammps[1]) > DRUM_TILT_DEG:
        return f"the codes disagree on the drum's mean tilt (> {DRUM_TILT_DEG:g} deg)"
    return ""


def run_drum(args, mat, work):
    state = flowing_drum()
    n = len(state["radius"])
    dt = drum_dt(mat, state)
    skin = 0.2 * float(state["radius"].min())
    data = os.path.join(work, "drum.data")
    write_drum_data(data, state, mat.density)
    steps = args.steps or max(100, int(3e6 / n))
    rates, balance = alternate(lambda ranks: run_lammps("drum.in", drum_vars(mat, dt, skin, data, steps, steps),
                                                        ranks, work),
                               drum_sim(state, mat, skin), steps, args.repeats)
    # the drum's physics: averages over CHECK_TIME s of flow from the start state, sampled alike
    check = int(round(CHECK_TIME / dt))
    lmp = {ranks: thermo_rows(run_lammps("drum.in", drum_vars(mat, dt, skin, data, check, SAMPLE), ranks, work))
           for ranks in (1, 2)}
    obs = {ranks: drum_observables(rows) for ranks, rows in lmp.items()}
    obs["td"] = drum_observables(taichi_rows(drum_sim(state, mat, skin), [row[0] for row in lmp[1]]))
    lammps = tuple((a + b) / 2 for a, b in zip(obs[1], obs[2]))
    print(f"\ndrum: {n} grains, periodic axis, dt = t_c/{DRUM.dt_fraction:g}, {steps} steps a repeat, median of "
          f"{args.repeats}; over {check} steps ({CHECK_TIME:g} s) of flow from the start: mean contacts/grain "
          f"and centre-of-mass tilt: LAMMPS 1 rank {obs[1][0]:.4f}, {obs[1][1]:.2f} deg; 2 ranks "
          f"{obs[2][0]:.4f}, {obs[2][1]:.2f} deg; taichi_dem {obs['td'][0]:.4f}, {obs['td'][1]:.2f} deg\n")
    return verdict(rates, balance, drum_disagreement(obs["td"], lammps))


def grain_bytes(sim) -> int:
    """Bytes per grain of the grain fields (state, wall histories, flags) and the grid."""
    return round((sim._group.nbytes + sim.contacts.grid._group.nbytes) / sim.n_particles)


def add_arguments(p):
    p.add_argument("--scene", default="both", choices=list(SCENES), help="which scene to time (default: both)")
    p.add_argument("--n", type=positive_int, default=10000, help="grains of the settled bed")
    dense_bed.add_replicate_argument(p)
    p.add_argument("--repeats", type=positive_int, default=3)
    p.add_argument("--steps", type=positive_int, default=None, help="steps per repeat (default: ~3e6 grain-steps)")


def run(args):
    if shutil.which("lmp") is None:
        sys.exit("lmp not found: apt-get install -y lammps")
    td.init()
    mat = td.Material()
    with tempfile.TemporaryDirectory() as work:
        # 1. physics agreement
        dt = td.dt_fraction(mat, 50)
        e_closed = td.restitution(mat)
        e_td = head_on(mat, td.Effects(limit_damping=False), speed=0.2, dt=dt).restitution
        e_lmp = lammps_collision(mat, 0.2, dt, work)
        print(f"head-on restitution: closed form {e_closed:.6f}, taichi_dem {e_td:.6f}, LAMMPS {e_lmp:.6f}")
        if abs(e_td - e_lmp) > 2e-3 or abs(e_lmp - e_closed) > 5e-3:
            sys.exit("the codes disagree on a two-grain collision: no timing is reported")
        # 2, 3. speed and physics, per scene
        runs = {"bed": run_bed, "drum": run_drum}
        refused = [scene for scene in SCENES[args.scene] if not runs[scene](args, mat, work)]
    if refused:
        sys.exit(f"no ratio for: {', '.join(refused)}")
