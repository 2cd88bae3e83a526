"""docs/benchmarks.md: every benchmark figure of the docs, each written by its own command.

Each section of the page is one benchmark command, run in a process of its own; its
Markdown output goes into the page as printed, under what it measures, the command, the
peer's set-up where there is a peer, and a line saying when, on which commit and on which
machine it ran (CPU model, the CPUs this process may use, the load average before and after:
a loaded machine shows). A section not rerun keeps its last output and its own line, so a
partial rerun never passes old figures off as new; ``--list`` says which sections ran on
code that has changed since.

    taichi-dem bench report                          # the default sections -> docs/benchmarks.md
    taichi-dem bench report --sections lammps drum   # rerun two, keep the others
    taichi-dem bench report --list                   # each section's commit, and whether the code changed since
"""
from __future__ import annotations

import dataclasses
import datetime
import os
import platform
import re
import shutil
import subprocess
import sys
import time

from ..core.cpus import usable_cpus
from ..io.atomic import write_text

DEFAULT_OUT = os.path.join("docs", "benchmarks.md")


@dataclasses.dataclass(frozen=True)
class Section:
    name: str
    title: str
    command: tuple          # arguments of ``taichi-dem``
    what: str               # what it measures, for the page
    peer: str = ""          # the other code's set-up, where there is one
    needs: str = ""         # a program it needs on PATH
    default: bool = True    # in the default set (False: long, opt-in by name)


LAMMPS_SETUP = (
    "LAMMPS (`lmp`, `pair_style granular`): `hooke` with velocity damping and `limit_damping`, "
    "`linear_history` tangential, `rolling sds` with k_roll = k_r / R*², the same floor or drum, dt, "
    "skin (0.2 R) and start state (the same settled bed; the drum's same flowing state, with a "
    "periodic axis, `fix wall/gran/region` on a rotating `region cylinder`). It runs on 1 and on 2 "
    "MPI ranks with `processors * * 1` for the bed and `processors 1 * 1` for the drum, so the "
    "2 ranks split the grains, bound one to a core (`mpirun --bind-to core`), as taichi_dem's "
    "workers are pinned one to a CPU; the better of the two is the ratio's denominator. Before a ratio is "
    "printed the benchmark checks: a two-grain restitution equal in both codes; contacts per grain "
    "within 1 % (bed); no LAMMPS rank holding more than 1.2x the mean grains; for the drum, the "
    "contacts per grain (7 %) and the bed's tilt (1.2°) over the first 0.2 s of flow. A ratio whose "
    "check fails is refused. Details: [lammps.md](lammps.md).")

SECTIONS = (
    Section("lammps", "taichi_dem against LAMMPS, side by side",
            ("bench", "lammps", "--scene", "both", "--n", "10000", "--repeats", "5"),
            "Particle-steps per second of a settled 10 000-grain bed (periodic in x and y, a floor, "
            "gravity, dt = t_c/50) and of the flowing default drum (928 grains, periodic axis, 30 rpm, "
            "dt = t_c/20), full model (+ rolling sds), f64; taichi_dem on the CPUs this process may "
            "use, LAMMPS on 1 and 2 ranks, alternating, medians of the repeats.",
            peer=LAMMPS_SETUP, needs="lmp"),
    Section("lammps-large", "taichi_dem against LAMMPS on a 200 000-grain bed",
            ("bench", "lammps", "--scene", "bed", "--n", "10000", "--replicate", "4", "5", "--repeats", "5"),
            "The settled 10 000-grain bed tiled 4 x 5 times over its periodic footprint (as LAMMPS's "
            "`replicate 4 5 1` does; both codes read the same tiled start), full model, f64, "
            "alternating, medians of 5; then taichi_dem's memory per grain.",
            peer=LAMMPS_SETUP, needs="lmp"),
    Section("lammps-million", "taichi_dem against LAMMPS on a 1 000 000-grain bed",
            ("bench", "lammps", "--scene", "bed", "--n", "10000", "--replicate", "10", "10", "--repeats", "3"),
            "The settled 10 000-grain bed tiled 10 x 10 times, as above, medians of 3; then "
            "taichi_dem's memory per grain.", peer=LAMMPS_SETUP, needs="lmp", default=False),
    Section("precision", "f32 against f64 on the 200 000-grain bed",
            ("bench", "bed", "--n", "10000", "--replicate", "4", "5", "--effects", "full (+ rolling sds)",
             "--precision", "f64", "f32", "--repeats", "5"),
            "The tiled 200 000-grain bed, full model, in f64 and in f32, timed in turn in each round, "
            "medians of 5; the last column is the median of f32's per-round speed ratio to f64."),
    Section("bed", "What each effect and wall costs: the dense bed",
            ("bench", "bed", "--n", "2000", "10000", "--zeroed", "--walls", "--repeats", "7"),
            "A dense settled bed per effect set, f64, medians of 7; the simulations of one N timed in "
            "turn in each round. A row marked (= ...) has the physics of the row it names with an "
            "effect compiled in but idle (zero coefficients, or planes out of reach); its last column "
            "is the median of its per-round speed ratio to that row: the cost of compiling the effect "
            "in. An effect that is off is not compiled and allocates nothing."),
    Section("drum", "What each effect costs: the default drum",
            ("bench", "drum", "--zeroed", "--repeats", "7"),
            "The default drum (928 grains, 30 rpm, dt = t_c/20) from its settled bed, with end walls "
            "and with a periodic axis, per effect set, f64, medians of 7, timed in turn."),
    Section("mesh", "A mesh drum against the analytic drum",
            ("bench", "drum", "--mesh", "--repeats", "7"),
            "The 64-flat mesh drum against the analytic drum with end walls, the same grains settled "
            "in each, full model, medians of 7."),
    Section("startup", "Time to the first step",
            ("bench", "startup", "--repeats", "3"),
            "Import, build and first step of the default drum in a fresh process, then its first "
            "re-sort and a second drum built in the same process to its first step, with an empty "
            "and with a warm offline kernel cache, medians of 3."),
    Section("profile", "Where a step's time goes",
            ("bench", "profile"),
            "Each phase of a step timed alone (loads, gather and update, the rebuild) and the step as "
            "it runs, for the 10 000-grain bed and the default drum, medians of 5; then the copy rate "
            "of one field by size and the roofline estimate."),
    Section("scaling", "The dense bed from 10 000 to 200 000 grains",
            ("bench", "bed", "--n", "10000", "50000", "200000", "--effects", "full (+ rolling sds)",
             "--repeats", "5"),
            "The full model at three sizes, medians of 5. The 200 000-grain bed is settled once and "
            "cached (about 20 min on 2 cores).", default=False),
    Section("sweep", "What a local Dask sweep buys",
            ("bench", "sweep", "--points", "4", "--repeats", "3"),
            "Four small drum points on a local Dask cluster of 2 workers, against 1 worker and against "
            "one process running them in turn, warm kernel cache, medians of 3.", default=False),
)
BY_NAME = {s.name: s for s in SECTIONS}

HEADER = """# Benchmarks

Every figure on this page was written by `taichi-dem bench report` (`taichi_dem/bench/report.py`):
each section is the output of the command it shows, run in a process of its own on the machine and
commit its *ran* line names. Rerun one with `taichi-dem bench report --sections NAME`;
`taichi-dem bench report --list` says which sections ran on code that has changed since.

Speeds are particle-steps per second: grains × steps / wall seconds, compilation excluded. On a
shared machine timings drift within the hour, so compare only figures of one section (one run);
the load average on each *ran* line shows how busy the machine was. No test asserts a speed.
What accuracy costs (error against time per time step and precision) is the study
`taichi-dem study`, written to `renders/accuracy_study/` (`accuracy_cost.md`, `.png`).
"""

_SECTION = re.compile(r"<!-- section (\S+) -->\n(.*?)<!-- end \1 -->\n", re.S)
_COMMIT = re.compile(r"commit `([0-9a-f]+)`")
#: git pathspecs (from the repository's top) of the code a figure depends on: the package, less
#: this page's own writer, whose layout changes no figure
_FIGURE_CODE = (":(top)taichi_dem", ":(top,exclude)taichi_dem/bench/report.py")


def machine() -> str:
    """The CPU model, the CPUs this process may use, memory and OS, in one phrase."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        model = names[0] if names else model
    except OSError:
        pass
    cpus = usable_cpus()
    memory = ""
    try:
        with open("/proc/meminfo") as f:
            kb = int(next(line for line in f if line.startswith("MemTotal")).split()[1])
        memory = f", {kb / 2 ** 20:.0f} GiB"
    except (OSError, StopIteration, ValueError):
        pass
    return f"{model}, {cpus.count} usable CPU{'s' if cpus.count != 1 else ''} of {os.cpu_count()}{memory}, " \
           f"{platform.system()} {platform.release()}"


def _git(*args) -> str:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True,
                              cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def commit() -> str:
    """The commit the package runs from, marked when its files differ from it."""
    head = _git("rev-parse", "--short=10", "HEAD")
    if not head:
        return "unknown (not a git checkout)"
    dirty = _git("status", "--porcelain", "--", *_FIGURE_CODE)
    return f"`{head}`" + (" with uncommitted changes to taichi_dem/" if dirty else "")


def _load() -> str:
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return "?"


def _command_text(section: Section) -> str:
    return "taichi-dem " + " ".join(f'"{a}"' if " " in a else a for a in section.command)


def run_section(section: Section) -> str:
    """Run one section's command; its Markdown block for the page."""
    if section.needs and shutil.which(section.needs) is None:
        raise SystemExit(f"taichi-dem bench report: section {section.name!r} needs {section.needs!r} on PATH")
    load_before, started = _load(), time.time()
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"== {section.name}: {_command_text(section)}", file=sys.stderr, flush=True)
    out = subprocess.run([sys.executable, "-m", "taichi_dem.cli", *section.command], stdout=subprocess.PIPE,
                         text=True)
    if out.returncode != 0:
        raise SystemExit(f"taichi-dem bench report: {_command_text(section)} exited {out.returncode}")
    minutes = (time.time() - started) / 60
    ran = (f"*Ran* {stamp} on commit {commit()}; {machine()}; load average {load_before} before, "
           f"{_load()} after; {minutes:.1f} min.")
    parts = [f"## {section.title}", "", section.what, ""]
    if section.peer:
        parts += [section.peer, ""]
    printed = "\n".join(line for line in out.stdout.strip().splitlines() if not line.startswith("[Taichi]"))
    parts += ["```bash", _command_text(section), "```", "", ran, "", printed, ""]
    return "\n".join(parts)


def _placeholder(section: Section) -> str:
    return (f"## {section.title}\n\n{section.what}\n\n```bash\n{_command_text(section)}\n```\n\n"
            f"*Not run on the current code*: `taichi-dem bench report --sections {section.name}` writes it.\n")


def read_sections(path: str) -> dict:
    """Section name -> its block, from a page this module wrote (none if there is no page)."""
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return {m.group(1): m.group(2) for m in _SECTION.finditer(f.read())}


def page(blocks: dict) -> str:
    body = [HEADER]
    for s in SECTIONS:
        body.append(f"<!-- section {s.name} -->\n{blocks.get(s.name) or _placeholder(s)}<!-- end {s.name} -->\n")
    return "\n".join(body)


def changed_since(block: str) -> str:
    """Whether the package changed since the commit a block ran on (``git diff`` of taichi_dem/)."""
    m = _COMMIT.search(block)
    if not m:
        return "not run"
    if "uncommitted" in block.split("\n*Ran*", 1)[-1].split("\n", 1)[0]:
        return f"{m.group(1)} + uncommitted changes: rerun"
    top = _git("rev-parse", "--show-toplevel")
    if not top:
        return f"{m.group(1)} (no git checkout to compare)"
    diff = subprocess.run(["git", "diff", "--quiet", m.group(1), "HEAD", "--", *_FIGURE_CODE], cwd=top)
    return f"{m.group(1)}: " + ("the code is the same" if diff.returncode == 0 else "the code changed since: rerun")


def add_arguments(p):
    p.add_argument("--sections", nargs="+", choices=[s.name for s in SECTIONS], metavar="NAME",
                   help="sections to run (default: " + " ".join(s.name for s in SECTIONS if s.default)
                        + "; also: " + " ".join(s.name for s in SECTIONS if not s.default) + ")")
    p.add_argument("--out", default=DEFAULT_OUT, help="the page to write (default: %(default)s)")
    p.add_argument("--list", action="store_true", help="say which sections ran on which commit, and stop")


def run(a):
    blocks = read_sections(a.out)
    if a.list:
        for s in SECTIONS:
            print(f"{s.name:8s} {changed_since(blocks.get(s.name, ''))}")
        return
    for name in a.sections or [s.name for s in SECTIONS if s.default]:
        blocks[name] = run_section(BY_NAME[name])
        write_text(a.out, page(blocks))         # after each section: an interrupted report keeps what ran
        print(f"wrote section {name!r} of {a.out}", file=sys.stderr)
