"""Where a step's time goes: each phase timed on its own, for the bed and the default drum.

Phases, each as a kernel of its own over the same fields the step uses:
pair + wall loads (phase 1 of a step), gather + update (phase 2), the
rebuild, an empty kernel launch, and one empty parallel loop handed to
Taichi's thread pool. Then the step as it runs (``Simulation.step``), with
its rebuilds per 1000 steps. Medians of ``--repeats`` rounds. Last, a roofline
estimate (:mod:`taichi_dem.bench.roofline`): the machine's measured ceilings, the
work per particle-step of each scene, and how far each phase is from its bound.

    taichi-dem bench profile --threads 1
    taichi-dem bench profile --threads 2
"""
import statistics
import time

import taichi as ti

import taichi_dem as td
from ..engine import step_kernels

from . import dense_bed, drum_effects, roofline
from ..core.arguments import positive_int


def _scenes(mat, n_bed):
    pos = dense_bed.settled_bed(n_bed, mat)
    yield f"bed {n_bed}", dense_bed.make_sim(pos, mat, dense_bed.EFFECT_SETS["full (+ rolling sds)"])
    p, r = drum_effects.settled_drum()
    yield f"drum {len(p)}", drum_effects.make_sim(p, r, mat, td.Effects(), "end walls")


def _per_call_us(fn, calls, repeats):
    fn()
    ti.sync()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        ti.sync()
        out.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(out)


def add_arguments(p):
    p.add_argument("--n", type=positive_int, default=10000, help="grains in the bed")
    p.add_argument("--repeats", type=positive_int, default=5)
    p.add_argument("--threads", type=positive_int, default=None, help="CPU threads (default: all)")


def run(args):
    td.init(threads=args.threads)
    mat = td.Material()
    flag = ti.field(ti.i32, ())

    @ti.kernel
    def empty():
        pass

    @ti.kernel
    def one_parallel_loop():
        for _ in range(1024):          # two of Taichi's 512-iteration CPU chunks
            flag[None] = 0

    print(f"threads: {args.threads or 'all'}; median of {args.repeats} rounds; times per call [us]\n")
    print("| scene | workers | pair + wall loads | gather + update | rebuild | step (as run) | "
          "rebuilds / 1000 steps | particle-steps/s |")
    print("|---|---|---|---|---|---|---|---|")
    measured = []
    for name, sim in _scenes(mat, args.n):
        dense_bed.warm_up(sim, 200)

        @ti.kernel
        def loads(s: ti.template(), pool: ti.template(), meshes: ti.template()):
            for i in range(s.state.n):
                plane_turns, mesh_turns = step_kernels.wall_turns(s, 0)
                step_kernels.grain_loads(s, pool, meshes, i, plane_turns, mesh_turns)

        @ti.kernel
        def update(s: ti.template(), pool: ti.template(), meshes: ti.template()):
            for i in range(s.state.n):
                _, next_mesh_turns = step_kernels.wall_turns(s, 1)
                step_kernels.gather_and_update(s, pool, meshes, i, next_mesh_turns)

        n = sim.n_particles
        calls = max(20, int(2e5 / n))
        snap = sim.state.to_numpy()       # the phase kernels move the grains: put them back after
        t_loads = _per_call_us(lambda: loads(sim, sim.pool, sim.contacts.mesh_lists), calls, args.repeats)
        t_update = _per_call_us(lambda: update(sim, sim.pool, sim.contacts.mesh_lists), calls, args.repeats)
        t_rebuild = _per_call_us(lambda: sim.contacts.grid.build(sim.state, sim.pool, sim.pool, 1), 5, args.repeats)
        for key in ("position", "velocity", "angular_velocity"):
            getattr(sim.state, key).from_numpy(snap[key].astype(getattr(sim.state, key).to_numpy().dtype))
        sim.contacts.rebuild()
        steps = max(200, int(3e6 / n))
        r0, s0 = sim.rebuilds, sim.steps
        t_step = _per_call_us(lambda: sim.step(steps), 1, args.repeats) / steps
        rebuilds = 1000 * (sim.rebuilds - r0) / (sim.steps - s0)
        print(f"| {name} | {sim._team.workers} | {t_loads:.0f} | {t_update:.0f} | {t_rebuild:.0f} | "
              f"{t_step:.0f} | {rebuilds:.1f} | {n / t_step * 1e6:.3e} |", flush=True)
        listed = float(sim.pool.count.to_numpy().sum()) / n
        measured.append((name, n, listed, sim.touching_pairs() / n, t_loads, t_update, t_step, sim._team.workers))
    print(f"\nempty kernel launch: {_per_call_us(empty, 2000, args.repeats):.1f} us; one parallel loop "
          f"handed to Taichi's thread pool: {_per_call_us(one_parallel_loop, 2000, args.repeats):.1f} us")
    _print_roofline(measured)


def _print_roofline(measured):
    """The bound of each scene's step and phases against the measured ceilings."""
    threads = max(m[-1] for m in measured)
    ceil = roofline.ceilings(threads)
    print(f"\nroofline, {threads} thread(s): f64 multiply-add {ceil['flop/s']:.2e} flop/s, copy "
          f"{ceil['cache B/s'] / 1e9:.1f} GB/s in cache, {ceil['memory B/s'] / 1e9:.1f} GB/s from memory")
    sizes = ", ".join(f"{mib} MiB {rate / 1e9:.1f}" for mib, rate in ceil["copy B/s"].items())
    print(f"copy of one field of {sizes} GB/s")
    print("\n| scene | pairs listed / touching per grain | flops / p-s | bytes / p-s | bound [us/step] "
          "(flops, cache) | step / bound | loads / its bound | update / its bound |")
    print("|---|---|---|---|---|---|---|---|")
    for name, n, listed, touching, t_loads, t_update, t_step, workers in measured:
        flops, nbytes = roofline.work_per_particle_step(listed, touching)
        # a one-worker scene runs on one thread: its ceiling is one thread's
        share = workers / threads
        bound = n * max(flops / (ceil["flop/s"] * share), nbytes / ceil["cache B/s"]) * 1e6
        f_loads = n * (touching * (roofline.FLOPS_LISTED + roofline.FLOPS_TOUCHING)
                       + (listed - touching) * roofline.FLOPS_LISTED + 9)
        f_update = n * (listed * roofline.FLOPS_GATHER + roofline.FLOPS_GRAIN - 9)
        b_loads = n * (listed * roofline.BYTES_LISTED + touching * roofline.BYTES_TOUCHING + 0.5 * roofline.BYTES_GRAIN)
        b_update = n * (listed * roofline.BYTES_GATHER + 0.5 * roofline.BYTES_GRAIN)
        # the phase kernels run as Taichi loops on every thread
        bound_loads = max(f_loads / ceil["flop/s"], b_loads / ceil["cache B/s"]) * 1e6
        bound_update = max(f_update / ceil["flop/s"], b_update / ceil["cache B/s"]) * 1e6
        print(f"| {name} | {listed:.2f} / {touching:.2f} | {flops:.0f} | {nbytes:.0f} | {bound:.0f} | "
              f"{t_step / bound:.1f} | {t_loads / bound_loads:.1f} | {t_update / bound_update:.1f} |")
