"""Material parameters (the abstract's Table 1) and the effects a scene asks for.

Both are frozen dataclasses, validated on construction: a scene builds them
once and hands them to :class:`taichi_dem.Simulation`, which compiles only the
effects asked for.
"""
from __future__ import annotations

import dataclasses
import math

from ..core.arguments import finite_vector, non_negative, positive
from ..laws import registry


def _choices(slot: str, first) -> tuple:
    """The registered choices of ``slot``, ``first`` first, ``None`` (off) last."""
    names = registry.choices(slot)
    return (first,) + tuple(n for n in names if n != first)


#: Normal laws a scene may pick (docs/model.md, "Normal force").
NORMAL_MODELS = _choices("normal", "linear")
#: Rolling-resistance models a scene may pick (docs/model.md, "Rolling resistance").
ROLLING_MODELS = _choices("rolling", "sds")
#: Twisting-resistance models (docs/model.md, "Twisting resistance"); off by default.
TWISTING_MODELS = _choices("twisting", "sds")

#: The contact coefficients, as the laws declare them (:mod:`taichi_dem.laws`): the
#: ``Material`` fields after density and radius, what a wall's own material contributes.
CONTACT_COEFFICIENTS = tuple(c.name for c in registry.coefficients())


def _with_contact_coefficients(cls):
    """Add one dataclass field per declared contact coefficient (default from its
    declaration) to ``cls``, and list them, with units, in its docstring."""
    lines = []
    for c in registry.coefficients():
        cls.__annotations__[c.name] = float
        setattr(cls, c.name, c.default)
        bound = "> 0" if c.positive else ">= 0"
        if c.maximum is not None:
            bound += f", <= {c.maximum:g}"
        lines.append(f"        {c.name}: {c.doc} [{c.unit}] ({bound}, default {c.default:.4g}).")
    cls.__doc__ = cls.__doc__.replace("        {coefficients}\n", "\n".join(lines) + "\n")
    return cls


@dataclasses.dataclass(frozen=True)
@_with_contact_coefficients
class Material:
    """Grain material and contact coefficients, SI units, Table 1 defaults.

    Attributes:
        density: grain density rho [kg m^-3].
        radius: default grain radius R [m] (particles may override it).
        {coefficients}

    The contact coefficients are those the laws declare (:mod:`taichi_dem.laws`, one
    module per law); each is validated with the bound its law gives. Zero is allowed
    for every coefficient not marked > 0: it switches that term off. The twisting
    defaults are not Table 1's (the abstract has no twisting law): see docs/model.md,
    "Twisting resistance"; nor are the Hertz ones (docs/model.md, "Hertz normal force").
    A wall given its own material (``PlaneWall(material=...)``) uses its
    contact coefficients only, never its density or radius.
    """

    density: float = 2.50e3
    radius: float = 1.00e-3

    def __post_init__(self):
        for name in ("density", "radius"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        for c in registry.coefficients():
            check = positive if c.positive else non_negative
            value = check(c.name, getattr(self, c.name))
            if c.maximum is not None and value > c.maximum:
                raise ValueError(f"{c.name} must be <= {c.maximum:g}, got {value!r}")
            object.__setattr__(self, c.name, value)

    def mass(self, radius: float | None = None) -> float:
        """Mass [kg] of a grain of the given radius (default: ``self.radius``)."""
        r = self.radius if radius is None else radius
        return 4.0 / 3.0 * math.pi * self.density * r**3

    def inertia(self, radius: float | None = None) -> float:
        """Moment of inertia [kg m^2] of a solid sphere, 2/5 m R^2."""
        r = self.radius if radius is None else radius
        return 0.4 * self.mass(r) * r**2


@dataclasses.dataclass(frozen=True)
class Effects:
    """Which effects a simulation computes; everything else is compiled out.

    Attributes:
        tangential: Cundall-Strack tangential spring-dashpot with Coulomb cap
            (eqs. 2-4). Off: no tangential force and no ``xi_t`` history.
        rolling: ``"sds"`` (spring-dashpot-slider, eqs. 5-6, with ``theta_r``
            history), ``"viscous"`` (``tau_r = -eta_r omega_rel``, no history)
            or ``None`` (no rolling resistance).
        gravity: acceleration vector [m s^-2], or ``None`` for none.
        limit_damping: clamp the normal force at zero so that the dashpot never
            pulls grains together (docs/model.md, eq. 1). ``False`` keeps the
            literal eq. (1).
        twisting: ``"sds"`` (spring-dashpot-slider about the contact normal,
            with a ``theta_tw`` history) or ``None`` (the default: the abstract
            has no twisting law).
        normal: the normal law: ``"linear"`` (eq. 1, ``k_n``, ``gamma_n``; the
            default) or ``"hertz"`` (``youngs_modulus``, ``poisson_ratio``,
            ``gamma_hz``; docs/model.md, "Hertz normal force"); the choices are
            :data:`NORMAL_MODELS`, the laws registered for the slot.

    Each slot's choice names a registered law (:mod:`taichi_dem.laws.registry`);
    :meth:`law` gives it, and the kernels compile only the laws chosen.
    """

    tangential: bool = True
    rolling: str | None = "sds"
    gravity: tuple | None = (0.0, 0.0, -9.81)
    limit_damping: bool = True
    twisting: str | None = None
    normal: str = "linear"

    def __post_init__(self):
        if not isinstance(self.tangential, bool):
            raise TypeError(f"tangential must be True or False, got {self.tangential!r}")
        if not isinstance(self.limit_damping, bool):
            raise TypeError(f"limit_damping must be True or False, got {self.limit_damping!r}")
        for slot, allowed in (("normal", NORMAL_MODELS), ("rolling", ROLLING_MODELS),
                              ("twisting", TWISTING_MODELS)):
            value = getattr(self, slot)
            if not (value is None or isinstance(value, str)) or value not in allowed:
                raise ValueError(f"{slot} must be one of {allowed}, got {value!r}")
        if self.gravity is not None:
            object.__setattr__(self, "gravity", finite_vector("gravity", self.gravity))

    def choice(self, slot: str):
        """The name of the law chosen for ``slot`` (``tangential=True`` is ``"linear"``)."""
        if slot == "tangential":
            return "linear" if self.tangential else None
        return getattr(self, slot)

    def law(self, slot: str) -> registry.SubModel:
        """The registered law chosen for ``slot`` (its ``response`` is ``None`` when off)."""
        return registry.law(slot, self.choice(slot))

    def on(self, slot: str) -> bool:
        """True when ``slot`` is switched on (its law is compiled in)."""
        return self.law(slot).response is not None

    def laws(self) -> tuple:
        """The chosen law of every slot, in slot order."""
        return tuple(self.law(slot) for slot in registry.SLOTS)

    def coefficient_names(self) -> tuple:
        """Members of the coefficient struct the chosen laws read, each once, in slot order."""
        names = {}
        for model in self.laws():
            names.update(dict.fromkeys(model.device_names()))
        return tuple(names)

    def _keeps(self, history: str) -> bool:
        return any(h.name == history for model in self.laws() for h in model.histories)

    @property
    def rolling_history(self) -> bool:
        """True when contacts carry a rolling-spring history ``theta_r``."""
        return self._keeps("theta_r")

    @property
    def rolling_viscous(self) -> bool:
        """True for the viscous rolling model (no history)."""
        return self.rolling == "viscous"

    @property
    def twisting_history(self) -> bool:
        """True when contacts carry a twisting-spring history ``theta_tw``."""
        return self._keeps("theta_tw")

    @property
    def has_gravity(self) -> bool:
        return self.gravity is not None
