"""The contact coefficients on the device: one row per material.

Row 0 holds the grains' material; each distinct wall material (a wall's
``material`` or a drum's ``end_wall_material``) gets a row of its own, and each
wall surface reads its row, fixed at compile time. The members are those the
chosen laws read (``Effects.coefficient_names()``, from the laws' declarations in
:mod:`taichi_dem.laws`): a law that is off has none here. Each law gives its row
values for a contact of the grains with the row's material (most copy the row
material's coefficients; Hertz's E* mixes the grains' and the wall's moduli). Every
row also carries dt [s], (skin/2)^2 [m^2] and gravity [m/s^2] (only row 0's are read).
"""
import numpy as np
import taichi as ti

from ..core import host_copies
from ..core.field_groups import FieldGroup

#: The members every row has, whatever the laws.
STEP_SCALARS = ("dt", "half_skin_sq")


class CoefficientTable:
    """The rows of ``grains`` and of the walls' own materials; ``wall_rows[w]``: the row
    of each surface of wall ``w``; ``effects`` picks the laws, and so the members."""

    def __init__(self, grains, walls, effects):
        self.materials = [grains]
        self.wall_rows = [tuple(self._row(m) for m in w.surface_materials) for w in walls]
        self.laws = effects.laws()
        self.scalars = effects.coefficient_names() + STEP_SCALARS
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
        members = {name: real for name in self.scalars} | {"gravity": ti.types.vector(3, real)}
        self.field = self._group.struct(members, (len(self.materials),))
        self._group.finalize()
        return self.field

    @property
    def group(self):
        """The field group of the table (None before :meth:`allocate`)."""
        return self._group

    def row_values(self, grains, partner) -> dict:
        """The chosen laws' members for a contact of ``grains`` with ``partner``'s row."""
        values = {}
        for model in self.laws:
            values |= model.device_row(grains, partner)
        return values

    def write(self, grains, dt: float, skin: float, gravity):
        """Write every row, with ``grains`` as row 0's material."""
        dtype = np.float32 if self.real == ti.f32 else np.float64
        materials = [grains] + self.materials[1:]
        rows = len(materials)
        per_row = [self.row_values(grains, m) for m in materials]
        values = {name: [row[name] for row in per_row] for name in self.scalars if name not in STEP_SCALARS}
        values |= {"dt": [dt] * rows, "half_skin_sq": [(0.5 * skin) ** 2] * rows}
        values = {k: np.array(v, dtype=dtype) for k, v in values.items()}
        values["gravity"] = np.tile(np.array(gravity or (0.0, 0.0, 0.0), dtype=dtype), (rows, 1))
        host_copies.write([(self.field, values)])

    def destroy(self):
        if self._group is not None:
            self._group.destroy()
