"""The contact-law registry: each law module declares what it is, once.

A contact is the sum of four *slots*, as in LAMMPS's ``pair granular``: the normal
force, the tangential force, the rolling torque and the twisting torque. Each choice
for a slot (``"linear"`` or ``"hertz"`` normal, ``"sds"`` rolling, ``None`` for off, ...)
is a :class:`SubModel`, declared and :func:`register`-ed by its module in
``taichi_dem/laws/``. The declaration says everything the rest of the code needs to
know about the law, so that nothing spells it a second time:

* its coefficients (name, unit, default, doc, bound): ``Material``'s contact fields,
  their validation and the coefficient struct on the device are made from them;
* its histories (name, width, unit, sign when a pair's grains swap roles): the contact
  pool's history list, checkpoints and re-sorting follow them;
* ``response``: a ``ti.func`` with the slot's uniform signature (see :data:`SLOTS`) that
  reads its coefficients from the struct row and calls the law's pure ``ti.func``;
* ``stability``: its mode ``(w^2 [1/s^2], c [1/s])`` in the two-body linearisation of one
  contact, for :mod:`taichi_dem.model.timestep`;
* ``contact_time`` / ``restitution``: closed forms of a head-on collision, where they exist.

This module imports no Taichi and no :mod:`taichi_dem.model.material`: it is the bottom layer.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

#: The slots, in the order a contact applies them, and each one's ``response`` signature
#: (the ``ti.func`` a law gives; ``c`` is the struct row of the contact's coefficients;
#: ``xi_t`` and ``theta_r`` come already turned into the contact plane):
SLOTS = {
    "normal": "response(delta, v_n, r_star, c, limit_damping: ti.template()) -> f_n",
    "tangential": "response(xi_t, v_ij, v_n, n, spin_i, spin_j, f_n_abs, c) -> (f_t, xi_t)",
    "rolling": "response(theta_r, omega_rel, n, f_n_abs, r_star, c) -> (tau_r, theta_r)",
    "twisting": "response(theta_tw, omega_rel, n, f_n_abs, c) -> (moment, theta_tw)",
}


@dataclasses.dataclass(frozen=True)
class Coefficient:
    """One contact coefficient: a field of ``Material``.

    Attributes:
        name: the ``Material`` field name (with the unit in ``unit``).
        unit: SI unit, e.g. ``"N m^-1"``; ``"-"`` for none.
        default: the default value.
        doc: one line: what it is (and which choice uses it).
        positive: ``True``: must be > 0; ``False``: must be >= 0 (0 switches the term off).
        maximum: an inclusive upper bound, or ``None``.
        device: ``True`` when the kernels read it (a member of the coefficient struct,
            unless the law's ``device`` says otherwise); ``False`` for host-only values.
    """

    name: str
    unit: str
    default: float
    doc: str
    positive: bool = False
    maximum: float | None = None
    device: bool = True


@dataclasses.dataclass(frozen=True)
class History:
    """A per-contact history a law keeps.

    Attributes:
        name: the field name in the contact pool and the walls' history.
        width: 1 (scalar) or 3 (vector).
        unit: SI unit.
        swap_sign: factor the value takes when the pair's grains swap roles (i <-> j).
    """

    name: str
    width: int
    unit: str
    swap_sign: float


@dataclasses.dataclass(frozen=True)
class TwoBody:
    """One contact seen as a two-body oscillator, for the stability bound and closed forms.

    Attributes:
        grains: the grains' ``Material``.
        partner: the ``Material`` whose contact coefficients the contact uses (the grains'
            for a pair, a wall's own material for a grain on such a wall).
        wall: ``True`` for a grain on a wall (infinite partner mass and radius).
        m_star: reduced mass [kg]; r_star: effective radius R* [m].
        mass_rate: ``1/m_i + 1/m_j`` [1/kg] (a wall: ``1/m_i``).
        spin_rate: ``1/I_i + 1/I_j`` [1/(kg m^2)].
        mobility: ``1/m_i + 1/m_j + R_i^2/I_i + R_j^2/I_j`` [1/kg], the tangential mode's.
        speed: normal impact speed [m/s] (the laws whose stiffness depends on the overlap
            use it: ``Material.impact_speed`` unless a caller gives one).
    """

    grains: object
    partner: object
    wall: bool
    m_star: float
    r_star: float
    mass_rate: float
    spin_rate: float
    mobility: float
    speed: float

    @staticmethod
    def of_grains(material, radius_i: float, radius_j: float, speed: float) -> "TwoBody":
        """Two grains of ``material`` with radii ``radius_i``, ``radius_j`` [m]."""
        m_i, m_j = material.mass(radius_i), material.mass(radius_j)
        in_i, in_j = material.inertia(radius_i), material.inertia(radius_j)
        return TwoBody(grains=material, partner=material, wall=False,
                       m_star=m_i * m_j / (m_i + m_j),
                       r_star=radius_i * radius_j / (radius_i + radius_j),
                       mass_rate=1.0 / m_i + 1.0 / m_j, spin_rate=1.0 / in_i + 1.0 / in_j,
                       mobility=(1.0 / m_i + radius_i**2 / in_i) + (1.0 / m_j + radius_j**2 / in_j),
                       speed=speed)

    @staticmethod
    def on_wall(material, radius: float, wall_material, speed: float) -> "TwoBody":
        """A grain of ``material`` and ``radius`` [m] on a wall with ``wall_material``'s
        coefficients (``None``: the grains')."""
        m, inertia = material.mass(radius), material.inertia(radius)
        return TwoBody(grains=material, partner=material if wall_material is None else wall_material,
                       wall=True, m_star=m, r_star=radius, mass_rate=1.0 / m,
                       spin_rate=1.0 / inertia, mobility=1.0 / m + radius**2 / inertia, speed=speed)


@dataclasses.dataclass(frozen=True)
class SubModel:
    """One choice for one slot: a contact law, or ``name=None`` for the slot switched off.

    Attributes:
        slot: one of :data:`SLOTS`.
        name: the choice's name as ``Effects`` spells it (``None``: off).
        summary: one line, e.g. the equation.
        coefficients: its :class:`Coefficient` s.
        histories: its :class:`History` s (a slot's laws share the slot's history name:
            ``xi_t`` tangential, ``theta_r`` rolling, ``theta_tw`` twisting).
        response: the ``ti.func`` of the slot's signature; ``None`` when off.
        stability: ``f(TwoBody) -> (w2 [1/s^2], c [1/s])`` of its linearised mode, or
            ``None`` (no mode).
        contact_time: ``f(TwoBody) -> t_c [s]`` of a head-on collision (normal laws).
        restitution: ``f(TwoBody) -> e [-]`` of a head-on collision (normal laws).
        device: the coefficient-struct members the ``response`` reads, when they are not
            simply its device coefficients (a law may combine the grains' and the
            partner's values, as Hertz's E*), and ``device_values(grains, partner) ->
            tuple`` gives their values in that order.
    """

    slot: str
    name: str | None
    summary: str = ""
    coefficients: tuple = ()
    histories: tuple = ()
    response: object = None
    stability: Callable | None = None
    contact_time: Callable | None = None
    restitution: Callable | None = None
    device: tuple | None = None
    device_values: Callable | None = None

    def device_names(self) -> tuple:
        """Names of the coefficient-struct members this law reads."""
        if self.device is not None:
            return self.device
        return tuple(c.name for c in self.coefficients if c.device)

    def device_row(self, grains, partner) -> dict:
        """Values of :meth:`device_names` for a contact of ``grains`` with ``partner``
        (``partner`` is ``grains`` for a pair of grains, or a wall's own material)."""
        if self.device_values is not None:
            return dict(zip(self.device, self.device_values(grains, partner)))
        return {name: getattr(partner, name) for name in self.device_names()}


_LAWS: dict = {}            # (slot, name) -> SubModel, in registration order


def register(model: SubModel) -> SubModel:
    """Add ``model`` to the registry (its module calls this at import); returns it."""
    if model.slot not in SLOTS:
        raise ValueError(f"slot must be one of {tuple(SLOTS)}, got {model.slot!r}")
    key = (model.slot, model.name)
    if key in _LAWS and _LAWS[key] is not model:
        raise ValueError(f"a {model.slot} law named {model.name!r} is already registered")
    if (model.name is None) != (model.response is None):
        raise ValueError(f"{model.slot} law {model.name!r}: a response exactly when it is not off")
    known = {c.name: c for m in _LAWS.values() for c in m.coefficients}
    for c in model.coefficients:
        if c.name in known and known[c.name] != c:
            raise ValueError(f"coefficient {c.name!r} is declared differently by two laws")
    _LAWS[key] = model
    return model


def choices(slot: str) -> tuple:
    """The registered choices of ``slot``: names in registration order, then ``None`` if it
    can be switched off."""
    names = [name for (s, name) in _LAWS if s == slot]
    return tuple(n for n in names if n is not None) + ((None,) if None in names else ())


def law(slot: str, name) -> SubModel:
    """The registered law ``name`` of ``slot``; ``ValueError`` listing the choices if none."""
    if slot not in SLOTS:
        raise ValueError(f"slot must be one of {tuple(SLOTS)}, got {slot!r}")
    try:
        return _LAWS[(slot, name)]
    except (KeyError, TypeError):
        raise ValueError(f"{slot} must be one of {choices(slot)}, got {name!r}") from None


def laws() -> tuple:
    """Every registered law, in registration order."""
    return tuple(_LAWS.values())


def coefficients() -> tuple:
    """Every law's coefficients, each once, in registration order."""
    seen = {}
    for model in _LAWS.values():
        for c in model.coefficients:
            seen.setdefault(c.name, c)
    return tuple(seen.values())


def histories() -> tuple:
    """Every law's histories, each name once, in slot order."""
    seen = {}
    for slot in SLOTS:
        for model in _LAWS.values():
            if model.slot == slot:
                for h in model.histories:
                    seen.setdefault(h.name, h)
    return tuple(seen.values())


def oscillator_bound(w2: float, c: float) -> float:
    """Largest stable step h [s] of symplectic Euler on ``x'' + c x' + w2 x = 0``:
    ``(sqrt(c^2 + 4 w2) - c) / w2`` (``2 / c`` for a pure decay, inf for nothing)."""
    if w2 <= 0.0:
        return math.inf if c <= 0.0 else 2.0 / c
    return (math.sqrt(c * c + 4.0 * w2) - c) / w2
