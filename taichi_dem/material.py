"""Material parameters (the abstract's Table 1) and the effects a scene asks for.

Both are frozen dataclasses, validated on construction: a scene builds them
once and hands them to :class:`taichi_dem.Simulation`, which compiles only the
effects asked for.
"""
from __future__ import annotations

import dataclasses
import math

from ._validate import finite_vector, non_negative, positive

#: Rolling-resistance models a scene may pick (docs/model.md, "Rolling resistance").
ROLLING_MODELS = ("sds", "viscous", None)
#: Twisting-resistance models (docs/model.md, "Twisting resistance"); off by default.
TWISTING_MODELS = ("sds", None)

# Twisting defaults: Marshall's relations k_tw = k_t a^2 / 2, gamma_tw = gamma_t a^2 / 2,
# mu_tw = 2 mu a / 3 (J. Comput. Phys. 228, 1541, 2009; LAMMPS's "twisting marshall") for
# Table 1's k_t, gamma_t, mu at a contact radius a = R / 100 = 1e-5 m, the contact radius
# sqrt(R* delta_n) of a Table 1 grain carrying the weight of ~20 grains.
_A_TWIST = 1.0e-5


#: The contact coefficients: what a wall's own material contributes, what the kernels read.
CONTACT_COEFFICIENTS = ("k_n", "gamma_n", "k_t", "gamma_t", "mu", "eta_r", "k_r", "gamma_r", "mu_r",
                        "k_tw", "gamma_tw", "mu_tw")


@dataclasses.dataclass(frozen=True)
class Material:
    """Grain material and contact coefficients, SI units, Table 1 defaults.

    Attributes:
        density: grain density rho [kg m^-3].
        radius: default grain radius R [m] (particles may override it).
        k_n: normal spring stiffness [N m^-1].
        gamma_n: normal dashpot coefficient [kg s^-1].
        k_t: tangential spring stiffness [N m^-1].
        gamma_t: tangential dashpot coefficient [kg s^-1].
        mu: Coulomb friction coefficient [-].
        eta_r: viscous rolling-resistance coefficient [N m s] (rolling="viscous").
        k_r: rolling spring stiffness [N m rad^-1] (rolling="sds").
        gamma_r: rolling dashpot coefficient [N m s rad^-1] (rolling="sds").
        mu_r: rolling friction coefficient [-] (rolling="sds").
        k_tw: twisting spring stiffness [N m rad^-1] (twisting="sds").
        gamma_tw: twisting dashpot coefficient [N m s rad^-1] (twisting="sds").
        mu_tw: twisting friction length [m]: the twisting torque is capped at
            ``mu_tw |F_n|`` (twisting="sds").

    Zero is allowed for every coefficient except density, radius and k_n: it
    switches that term off. The twisting defaults are not Table 1's (the
    abstract has no twisting law): see docs/model.md, "Twisting resistance".
    A wall given its own material (``PlaneWall(material=...)``) uses its
    contact coefficients only, never its density or radius.
    """

    density: float = 2.50e3
    radius: float = 1.00e-3
    k_n: float = 1.00e4
    gamma_n: float = 1.00e-3
    k_t: float = 6.00e3
    gamma_t: float = 1.00e-3
    mu: float = 0.5
    eta_r: float = 2.00e-8
    k_r: float = 1.00e-6
    gamma_r: float = 1.00e-8
    mu_r: float = 5.00e-2
    k_tw: float = 0.5 * 6.00e3 * _A_TWIST**2           # 3.0e-7
    gamma_tw: float = 0.5 * 1.00e-3 * _A_TWIST**2      # 5.0e-14
    mu_tw: float = 2.0 / 3.0 * 0.5 * _A_TWIST          # 3.33e-6

    def __post_init__(self):
        for name in ("density", "radius", "k_n"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        for name in CONTACT_COEFFICIENTS[1:]:
            object.__setattr__(self, name, non_negative(name, getattr(self, name)))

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
    """

    tangential: bool = True
    rolling: str | None = "sds"
    gravity: tuple | None = (0.0, 0.0, -9.81)
    limit_damping: bool = True
    twisting: str | None = None

    def __post_init__(self):
        if not isinstance(self.tangential, bool):
            raise TypeError(f"tangential must be True or False, got {self.tangential!r}")
        if not isinstance(self.limit_damping, bool):
            raise TypeError(f"limit_damping must be True or False, got {self.limit_damping!r}")
        if self.rolling not in ROLLING_MODELS:
            raise ValueError(
                f"rolling must be one of {ROLLING_MODELS}, got {self.rolling!r}")
        if self.twisting not in TWISTING_MODELS:
            raise ValueError(
                f"twisting must be one of {TWISTING_MODELS}, got {self.twisting!r}")
        if self.gravity is not None:
            object.__setattr__(self, "gravity", finite_vector("gravity", self.gravity))

    @property
    def rolling_history(self) -> bool:
        """True when contacts carry a rolling-spring history ``theta_r``."""
        return self.rolling == "sds"

    @property
    def rolling_viscous(self) -> bool:
        """True for the viscous rolling model (no history)."""
        return self.rolling == "viscous"

    @property
    def twisting_history(self) -> bool:
        """True when contacts carry a twisting-spring history ``theta_tw``."""
        return self.twisting == "sds"

    @property
    def has_gravity(self) -> bool:
        return self.gravity is not None
