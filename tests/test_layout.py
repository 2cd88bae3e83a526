"""The package's layout: wings along the data flow, drawn from the imports themselves.

Every import of one taichi_dem module by another (at the top of a file or inside a
function) must go to the same wing or a lower one, and no chain of imports may return to
where it began. The ranks below are the architecture (docs/extending.md, "Where things
are"); a new module goes into a wing, not beside them.
"""
import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "taichi_dem"

#: wing -> rank along the data flow; an import may go down or sideways within a wing, never up.
WINGS = {
    "core": 0,                      # runtime, fields, particle state, CPU workers, argument checks
    "io": 1, "laws": 1,             # file formats; the contact laws (pure ti.funcs)
    "model": 2,                     # Material, Effects, coefficients, time step
    "walls": 3,                     # plane, drum, mesh walls and their motion
    "contacts": 4,                  # neighbour grid, contact pool, mesh contact lists, grain order
    "forces": 5,                    # the laws applied to pairs and walls
    "engine": 6,                    # Simulation, its build, the step kernels and their launches
    "analysis": 7, "render": 7,     # measurements; images
    "run": 8,                       # the scene runner and the recorders
    "scenes": 9,                    # scenes and their fillers
    "": 10,                         # the public API, ``import taichi_dem as td``
    "export": 11, "sweep": 11,      # apps on the API: LAMMPS decks, sweeps and calibration
    "bench": 12,                    # benchmarks and the accuracy-cost study
    "cli": 13,                      # the ``taichi-dem`` command
}


def _modules() -> dict:
    """Dotted module name (without ``taichi_dem.``; '' for the package) -> its file."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _imports(modules: dict) -> dict:
    """Module -> the package's modules it imports (``from . import x`` counts ``x``)."""
    graph = {}
    for name, path in modules.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        package = [p for p in package if p]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            bases = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[:len(package) - node.level + 1]
                    base += node.module.split(".") if node.module else []
                elif node.module and node.module.split(".")[0] == "taichi_dem":
                    base = node.module.split(".")[1:]
                else:
                    continue
                subs = [".".join(base + [a.name]) for a in node.names]
                # ``from x import name``: module x; ``from x import sub``: the submodule x.sub
                bases = [b if b in modules else ".".join(base) for b in subs]
            elif isinstance(node, ast.Import):
                bases = [a.name.split(".", 1)[1] if "." in a.name else "" for a in node.names
                         if a.name.split(".")[0] == "taichi_dem"]
            for b in bases:
                if b in modules and b != name:
                    targets.add(b)
        graph[name] = targets
    return graph


def _wing(module: str) -> str:
    return module.split(".")[0] if "." in module or module in WINGS else module


MODULES = _modules()
GRAPH = _imports(MODULES)


def test_every_module_is_in_a_wing():
    """No module lies loose at the package root: each sits in a folder of one job (or is
    the API ``__init__`` or the ``cli``)."""
    loose = sorted(m for m in MODULES if _wing(m) not in WINGS)
    assert not loose, f"modules outside every wing: {loose}"


def upward_imports(graph: dict) -> list:
    return sorted(f"{a} -> {b}" for a, targets in graph.items() for b in targets
                  if WINGS[_wing(b)] > WINGS[_wing(a)])


def import_circles(graph: dict) -> list:
    """Depth-first search for back edges: each closes a circle, returned as its path."""
    state, stack, circles = {}, [], []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == "open":
                circles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return circles


def test_no_import_runs_from_a_lower_wing_to_a_higher_one():
    upward = upward_imports(GRAPH)
    assert not upward, "imports against the data flow:\n" + "\n".join(upward)


def test_no_import_circle():
    """A file format or a state dict that constructed the class importing it would close one."""
    circles = import_circles(GRAPH)
    assert not circles, "import circles:\n" + "\n".join(" -> ".join(c) for c in circles)


@pytest.mark.parametrize("question, path", [
    ("where is the tangential law", "laws/tangential.py"),
    ("where is the step", "engine/step_kernels.py"),
    ("where is a mesh wall", "walls/mesh_wall.py"),
    ("where are the loads on a grain pair", "forces/pair_loads.py"),
])
def test_a_newcomer_finds_the_file_by_its_folder(question, path):
    assert (PACKAGE / path).is_file(), question


def test_the_graph_is_read_from_the_imports_and_its_checks_catch_both_faults():
    """Edges known to exist are in the graph (a relative ``from . import``, a relative
    ``from ..x import y``, a lazy import inside a function); and on a made-up graph the
    two checks find the upward edge and the circle that the layout once had."""
    assert "engine.step_kernels" in GRAPH["engine.host_stepper"]
    assert "io.checkpoint" in GRAPH["engine.simulation"]
    assert "scenes.options" in GRAPH["export.lammps"]          # imported inside add_arguments
    made_up = {"engine.simulation": {"io.checkpoint", "engine.state_dict"},
               "engine.state_dict": {"engine.simulation"}, "io.checkpoint": {"engine.simulation"},
               "walls.mesh_fields": {"contacts.grid"}, "contacts.grid": set()}
    assert upward_imports(made_up) == ["io.checkpoint -> engine.simulation", "walls.mesh_fields -> contacts.grid"]
    assert sorted(map(tuple, import_circles(made_up))) == [
        ("engine.simulation", "engine.state_dict", "engine.simulation"),
        ("engine.simulation", "io.checkpoint", "engine.simulation")]


def test_old_module_paths_still_import_as_the_moved_modules_with_a_warning():
    """A script written before the wings keeps running: the old path is the new module
    itself (not a copy: a monkeypatch or a global set through it acts on the real one)."""
    import importlib
    import subprocess
    import sys
    code = ("import warnings\n"
            "import taichi_dem as td\n"
            "warnings.simplefilter('error', DeprecationWarning)\n"
            "from taichi_dem.model import timestep\n"
            "try:\n    import taichi_dem.timestep\nexcept DeprecationWarning as e:\n    print(e)\n"
            "warnings.simplefilter('ignore', DeprecationWarning)\n"
            "from taichi_dem.mesh_shapes import drum_with_lifters\n"
            "from taichi_dem.walls.mesh_shapes import drum_with_lifters as new\n"
            "import taichi_dem.forces.pairs as old_pairs, taichi_dem.forces.pair_loads as pairs\n"
            "from taichi_dem.walls import Drum, WallSet\n"
            "print(drum_with_lifters is new, old_pairs is pairs, td.timestep is timestep,"
            " Drum is td.Drum)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines() == ["taichi_dem.timestep is now taichi_dem.model.timestep; the old path will go "
                                "in a later version", "True True True True"]
    assert importlib.import_module("taichi_dem.core.old_paths").MOVED_MODULES["resume"] == "engine.state_dict"
