"""LAMMPS's side of an export: taichi_dem's model in ``pair_style granular``'s terms, the deck's
text (commands, comments, variables) and the data file; the scenes' decks are in
:mod:`taichi_dem.export.lammps`."""
import dataclasses
import textwrap

import numpy as np

from ..model.material import Effects, Material

DATA = "data.grains"   # the data file's name in the output folder
COLUMN = 16            # a deck command is padded to this width, as in bench/lammps/*.in
WIDTH = 120            # a longer deck line goes on after LAMMPS's '&'
TEXT = 100             # comments are wrapped to this width
SETTLE, GRAINS = "settle", "grains"   # the tags of the grains' settling and Table 1 coefficients


# ---------------------------------------------------------------- the model in LAMMPS's units
def model_vars(mat, dt, skin):
    """The deck variables for Table 1's model. LAMMPS's rolling sds acts on the rolling
    displacement R* (omega_rel x n) with a force k_roll xi, whose torque is R* n x F: its
    k_roll [N/m] and gamma_roll [N s/m] are k_r / R*^2 and gamma_r / R*^2, with R* = R/2
    for two equal grains and R for a grain on a wall; mu_roll = mu_r (cap mu_r |F_n| R*)."""
    pair_r, wall_r = mat.radius / 2, mat.radius
    return {"kn": mat.k_n, "gn": mat.gamma_n, "kt": mat.k_t, "xgt": mat.gamma_t / mat.gamma_n,
            "mu": mat.mu, "kr": mat.k_r / pair_r**2, "gr": mat.gamma_r / pair_r**2,
            "krw": mat.k_r / wall_r**2, "grw": mat.gamma_r / wall_r**2, "mur": mat.mu_r,
            "dt": dt, "skin": skin}


def used_keys(effects: Effects) -> tuple:
    """The :func:`material_vars` keys the ``effects`` switched on read."""
    keys = ("kn", "gn")
    if effects.tangential:
        keys += ("kt", "xgt", "mu")
    if effects.rolling == "sds":
        keys += ("kr", "gr", "krw", "grw", "mur")
    if effects.twisting == "sds":
        keys += ("ktw", "gtw", "mutw")
    return keys


def material_vars(tag: str, material: Material, grain_radius: float, effects: Effects) -> dict:
    """``{name_tag: value}``: the coefficients of ``material`` in LAMMPS's units
    (:func:`model_vars`; R* from ``grain_radius`` [m], the grains', never a wall material's
    own radius) and the twisting ones, which need no conversion; those ``effects`` use."""
    values = model_vars(dataclasses.replace(material, radius=grain_radius), 0.0, 0.0)
    values.update(ktw=material.k_tw, gtw=material.gamma_tw, mutw=material.mu_tw)
    return {f"{key}_{tag}": values[key] for key in used_keys(effects)}


def granular_model(tag: str, effects: Effects, wall: bool = False) -> list:
    """The words of ``pair_coeff * *`` (or of ``fix wall/gran/region granular``, ``wall``:
    rolling R* = R) after the type pair: the model of ``effects`` with the coefficients
    named ``*_tag``. Frictionless grains get ``tangential linear_nohistory 0 0`` (LAMMPS
    requires a tangential model)."""
    v = lambda key: f"${{{key}_{tag}}}"
    words = ["hooke", v("kn"), v("gn"), "tangential"]
    words += ["linear_history", v("kt"), v("xgt"), v("mu")] if effects.tangential else ["linear_nohistory", 0, 0]
    if effects.rolling == "sds":
        words += ["rolling", "sds", v("krw" if wall else "kr"), v("grw" if wall else "gr"), v("mur")]
    if effects.twisting == "sds":
        words += ["twisting", "sds", v("ktw"), v("gtw"), v("mutw")]
    return words + ["damping", "velocity"] + (["limit_damping"] if effects.limit_damping else [])


def check_exportable(effects: Effects) -> None:
    """Refuse what LAMMPS's granular models cannot express exactly (``ValueError``)."""
    if effects.rolling == "viscous":
        raise ValueError("rolling 'viscous' has no exact LAMMPS form (rolling sds with k = 0 divides by k "
                         "when it slips); export with --rolling sds or none")


# ---------------------------------------------------------------- deck text
def command(name: str, *words) -> str:
    """One deck line: ``name`` padded to COLUMN, then ``words``; a line past WIDTH
    characters goes on after LAMMPS's ``&``, indented to the words' column."""
    lines, count = [f"{name:<{COLUMN - 1}}"], 0
    for word in map(str, words):
        if count and len(lines[-1]) + 1 + len(word) > WIDTH - 2:
            lines[-1] += " &"
            lines.append(" " * (COLUMN - 1))
            count = 0
        lines[-1] += " " + word
        count += 1
    return "\n".join(lines)


def comment(*paragraphs: str) -> str:
    """Comment lines (``# ``), each paragraph wrapped to TEXT."""
    return "\n".join(textwrap.fill(p, TEXT, initial_indent="# ", subsequent_indent="#   ")
                     for p in paragraphs)


def number(x: float) -> str:
    """``x`` exactly (17 significant digits, shortest form)."""
    return repr(float(x))


def variables(values: dict) -> str:
    """``variable name index value`` lines: the deck's numbers in one place, each a default
    that ``lmp -var name value`` overrides (floats exact, ints and strings as they are)."""
    return "\n".join(command("variable", name, "index", number(v) if isinstance(v, float) else v)
                     for name, v in values.items())


def system(boundary: str, processors=None) -> str:
    """Units, atom style and the box's boundary (``"f p f"``: periodic along y), the
    processor grid and the data file."""
    lines = [command("units", "si"), command("atom_style", "sphere"), command("atom_modify", "map", "array"),
             command("boundary", *boundary.split())]
    if processors:
        lines.append(command("processors", *processors.split()))
    lines += [command("newton", "off"), command("comm_modify", "vel", "yes"), command("read_data", DATA)]
    return "\n".join(lines)


def contacts(tag: str, effects: Effects) -> str:
    """The grain pairs' model with coefficients ``tag``, the neighbour lists (skin
    ``${skin}``, checked every step as taichi_dem's) and the integrator."""
    return "\n".join([command("pair_style", "granular"), command("pair_coeff", "*", "*", *granular_model(tag, effects)),
                      command("neighbor", "${skin}", "bin"),
                      command("neigh_modify", "delay", 0, "every", 1, "check", "yes"),
                      command("fix", "integrate", "all", "nve/sphere")])


def gravity(g) -> str:
    """``fix gravity`` of the acceleration vector ``g`` [m/s^2] (nothing for None)."""
    if g is None:
        return ""
    size = float(np.linalg.norm(g))
    return command("fix", "gravity", "all", "gravity", number(size), "vector", *(number(c / size) for c in g))


# ---------------------------------------------------------------- grains and box
def write_data(path, box, position, radius, density, velocity=None, angular_velocity=None):
    """A LAMMPS data file (atom_style sphere) of the grains in ``box`` ((lo, hi) in x, y, z
    [m]), with a Velocities section (v [m/s], omega [rad/s]) when ``velocity`` is given."""
    line = " ".join(["{:.17g}"] * 3)
    with open(path, "w") as f:
        f.write(f"taichi_dem grains\n\n{len(position)} atoms\n1 atom types\n\n")
        for a, (lo, hi) in zip("xyz", box):
            f.write(f"{lo:.17g} {hi:.17g} {a}lo {a}hi\n")
        f.write("\nAtoms # sphere\n\n")
        for k, (p, r) in enumerate(zip(position, radius)):
            f.write(f"{k + 1} 1 {2 * r:.17g} {density:.17g} {line.format(*p)}\n")
        if velocity is not None:
            f.write("\nVelocities\n\n")
            for k, (v, w) in enumerate(zip(velocity, angular_velocity)):
                f.write(f"{k + 1} {line.format(*v)} {line.format(*w)}\n")


def drum_box(drum_radius: float, length: float, periodic: bool) -> tuple:
    """The box [m] ((lo, hi) in x, y, z) of a drum about the y axis through the origin: 2 %
    wider than the drum across; along the axis the period, or 2 % past the end walls."""
    edge = 1.02 * drum_radius
    half = length / 2 if periodic else 1.02 * length / 2
    return (-edge, edge), (-half, half), (-edge, edge)
