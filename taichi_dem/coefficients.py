"""The contact coefficients on the device: one row per material.

Row 0 holds the grains' material; each distinct wall material (a wall's
``material`` or a drum's ``end_wall_material``) gets a row of its own, and each
wall surface reads its row, fixed at compile time. Every row also carries dt
[s], (skin/2)^2 [m^2] and gravity [m/s^2] (only row 0's are read).
"""
import numpy as np
import taichi as ti

from .fields import FieldGroup
from .material import CONTACT_COEFFICIENTS

SCALARS = CONTACT_COEFFICIENTS + ("dt", "half_skin_sq")


class CoefficientTable:
    """The rows of ``grains`` and of the walls' own materials; ``wall_rows[w]``: the row
    of each surface of wall ``w``."""

    def __init__(self, grains, walls):
        self.materials = [grains]
        self.wall_rows = [tuple(self._row(m) for m in w.surface_materials) for w in walls]
        self.field = None
        self._group = None

    def _row(self, material) -> int:
        if material is None:
            return 0
        if material not in self.materials[1:]:
            self.materials.append(material)
        return 1 + self.materials[1:].index(material)

    def allocate(self, real):
        """The struct field, in a tree of its own: on Vulkan a host write to a struct field
        has overwritten the next field of its tree."""
        self.real = real
        self._group = FieldGroup()
        members = {name: real for name in SCALARS} | {"gravity": ti.types.vector(3, real)}
        self.field = self._group.struct(members, (len(self.materials),))
        self._group.finalize()
        return self.field

    def write(self, grains, dt: float, skin: float, gravity):
        """Write every row, with ``grains`` as row 0's material."""
        dtype = np.float32 if self.real == ti.f32 else np.float64
        materials = [grains] + self.materials[1:]
        rows = len(materials)
        values = {name: [getattr(m, name) for m in materials] for name in CONTACT_COEFFICIENTS}
        values |= {"dt": [dt] * rows, "half_skin_sq": [(0.5 * skin) ** 2] * rows}
        values = {k: np.array(v, dtype=dtype) for k, v in values.items()}
        values["gravity"] = np.tile(np.array(gravity or (0.0, 0.0, 0.0), dtype=dtype), (rows, 1))
        self.field.from_numpy(values)

    def destroy(self):
        if self._group is not None:
            self._group.destroy()
