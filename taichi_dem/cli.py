"""The ``taichi-dem`` command: run scenes, the accuracy-cost study and the benchmarks.

    taichi-dem drum [options]        the default rotating drum -> renders/rotating_drum/
    taichi-dem collision [options]   head-on and oblique impacts against their closed forms
    taichi-dem collapse [options]    a granular column released by a gate -> renders/column_collapse/
    taichi-dem sweep SPEC.toml       many runs on Dask (local or --scheduler) -> DIR/results.csv
    taichi-dem calibrate SPEC.toml   parameters that match measured drum angles, on the sweep
    taichi-dem study [options]       what accuracy costs in time -> renders/accuracy_study/
    taichi-dem bench NAME [options]  benchmarks: bed, drum, lammps, startup, profile, sweep, report
    taichi-dem export lammps SCENE   a scene as a LAMMPS deck and data file, for an MPI cluster
    taichi-dem info                  version, Taichi arch, renderer, threads

A scene's options are the fields of its options dataclass (``taichi_dem.scenes.drum.DrumOptions``
and so on), so ``taichi-dem drum --rpm 45`` and ``drum.run(DrumOptions(rpm=45))`` are the same run.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys

from .scenes.options import add_options, options_from

SCENES = {   # subcommand: (module under taichi_dem.scenes, its options class, one-line help)
    "drum": ("drum", "DrumOptions", "the rotating drum (the main job): frames, movie, flow numbers"),
    "collision": ("collision", "CollisionOptions", "head-on and oblique impacts against their closed forms"),
    "collapse": ("collapse", "CollapseOptions", "a granular column released by a gate: frames, runout"),
}
BENCHMARKS = {   # bench NAME: (module under taichi_dem.bench, one-line help)
    "bed": ("dense_bed", "particle-steps/s of a dense settled bed, per effect set, wall set and N"),
    "drum": ("drum_effects", "particle-steps/s of the default drum, per effect set and wall set"),
    "lammps": ("lammps_vs_taichi", "side by side with LAMMPS's pair_style granular (needs lmp)"),
    "startup": ("startup", "time to the first step, cold and warm kernel cache"),
    "profile": ("profile", "each phase of a step timed alone, bed and drum"),
    "sweep": ("sweep_speedup", "a local Dask sweep on 2 workers against 1 worker and one process"),
    "report": ("report", "run the benchmarks of the docs and write docs/benchmarks.md"),
}


def _module(package: str, name: str):
    import importlib
    return importlib.import_module(f"taichi_dem.{package}.{name}")


def _run_scene(parser, name, args):
    module_name, cls_name, _ = SCENES[name]
    module = _module("scenes", module_name)
    options = options_from(parser, getattr(module, cls_name), args)
    try:
        result = module.run(options)
    except ValueError as e:
        sys.exit(f"taichi-dem {name}: {e}")
    print(module.summary(result))


def info() -> str:
    """What this installation runs on: versions, Taichi's arch, threads, renderer."""
    import taichi as ti

    import taichi_dem as td
    from .core.backend import WORKERS_FROM, cpu_threads, is_initialized, serial_below, threads_source
    from .core.cpus import usable_cpus
    from .render import ggui
    from importlib.metadata import PackageNotFoundError, version
    try:
        own = version("taichi_dem")
    except PackageNotFoundError:
        own = "not installed (run from a source tree)"
    requested = os.environ.get("TAICHI_DEM_ARCH", "cpu")
    if not is_initialized():
        td.init()
    cfg = ti.lang.impl.current_cfg()        # after ti.init: the arch actually in use
    on_cpu = cfg.arch in (ti.x64, ti.arm64)
    if on_cpu:
        n, source = cpu_threads(), threads_source()
        if not source.startswith("from "):          # a number given: say what the CPUs allow
            source += f"; usable: {usable_cpus().source}"
        threads = f"{n} Taichi CPU thread{'s' if n != 1 else ''} ({source})"
        if n > 1:
            from .core import pinning
            from .core.workers import team_size
            team = team_size(n)
            threads += (f"; a team of {team} workers, " + (f"pinned one to each of CPUs {pinning.pinned_cpus}"
                        if pinning.pinned_cpus else "not pinned (TAICHI_DEM_PIN_THREADS=0, or the "
                        "workers do not fill the affinity mask)") if team > 1 else "; one worker")
    else:
        threads = "GPU: every loop parallel"
    lines = [
        f"taichi_dem {own} ({os.path.dirname(os.path.abspath(td.__file__))})",
        f"python     {platform.python_version()} ({sys.executable})",
        f"taichi     {'.'.join(map(str, ti.__version__))}",
        f"arch       {cfg.arch.name} (asked for: {requested}; "
        f"set TAICHI_DEM_ARCH=gpu or td.init(arch='gpu') for a GPU)",
        f"threads    {threads}" + (f"; scenes of fewer than {WORKERS_FROM} grains step on one worker, "
                                f"up to {serial_below()} rebuild serially" if on_cpu else ""),
        "renderer   " + ("ggui (Vulkan, offscreen)" if ggui.available() else
                         "software (no working Vulkan for GGUI: apt-get install mesa-vulkan-drivers)"),
    ]
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    raw = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(prog="taichi-dem", description=__doc__, formatter_class=raw)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, cls_name, text) in SCENES.items():
        module = _module("scenes", module_name)
        sub = commands.add_parser(name, help=text, description=module.__doc__, formatter_class=raw)
        add_options(sub, getattr(module, cls_name))
        sub.set_defaults(func=lambda args, sub=sub, name=name: _run_scene(sub, name, args))
    from .sweep import command as sweep_command
    for name, text, add, func in (
            ("sweep", "many runs of a scene on Dask: a grid or list of points -> results.csv",
             sweep_command.add_sweep_arguments, sweep_command.sweep),
            ("calibrate", "find mu, mu_r or wall mu that match measured drum angles (on the sweep)",
             sweep_command.add_calibrate_arguments, sweep_command.calibrate)):
        module = _module("sweep", "spec" if name == "sweep" else "calibrate")
        sub = commands.add_parser(name, help=text, description=module.__doc__, formatter_class=raw)
        add(sub)
        sub.set_defaults(func=func)
    study = _module("bench", "accuracy_cost")
    sub = commands.add_parser("study", help="what accuracy costs: error against time per dt and precision",
                              description=study.__doc__, formatter_class=raw)
    study.add_arguments(sub)
    sub.set_defaults(func=study.run)
    bench = commands.add_parser("bench", help="benchmarks (they print figures; tests never time anything)",
                                description="Benchmarks. Run one with its options; each prints a Markdown table.")
    names = bench.add_subparsers(dest="benchmark", required=True, metavar="NAME")
    for name, (module_name, text) in BENCHMARKS.items():
        module = _module("bench", module_name)
        sub = names.add_parser(name, help=text, description=module.__doc__, formatter_class=raw)
        module.add_arguments(sub)
        sub.set_defaults(func=module.run)
    export = commands.add_parser("export", help="a scene written for another code: export lammps SCENE",
                                 description="Write a scene for another code (the same model and start).")
    formats = export.add_subparsers(dest="format", required=True, metavar="FORMAT")
    lammps = _module("export", "lammps")
    sub = formats.add_parser("lammps", help="in.SCENE and data.grains for LAMMPS's pair_style granular",
                             description=lammps.__doc__, formatter_class=raw)
    lammps.add_arguments(sub)
    sub.set_defaults(func=lammps.run)
    sub = commands.add_parser("info", help="version, Taichi arch, renderer found, thread count",
                              description="What this installation runs on.")
    sub.set_defaults(func=lambda args: print(info()))
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
