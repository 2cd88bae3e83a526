"""The walls of one simulation on the device: their parameters, and a contact history per
grain and wall surface.
"""
import numpy as np
import taichi as ti

from ..core import host_copies
from ..core.field_groups import FieldGroup
from .plane_and_drum import Drum, PlaneWall


@ti.data_oriented
class WallSet:
    """Fields of the walls of one simulation, and a contact history per grain and surface.

    ``planes`` / ``drums``: struct fields of the wall parameters (in the
    simulation's precision, so f64 runs keep f64 geometry); a plane's point and normal
    are as given, turned each step for a plane with an axis (``turning_planes``). ``xi_t``,
    ``theta_r`` and ``theta_tw``: (N, surfaces) histories, allocated only when
    the effect is on. ``plane_row`` / ``drum_row`` / ``drum_end_row``: each
    wall's row of the simulation's coefficient field (``rows[k]``: the rows of
    wall k's ``surface_materials``; 0 = the grains').
    """

    def __init__(self, group, walls, n_particles, real, effects, rows, plane_motion):
        vec = ti.types.vector(3, real)
        self._dtype = np.float32 if real == ti.f32 else np.float64
        self.walls = tuple(walls)
        self.planes = [w for w in walls if isinstance(w, PlaneWall)]
        self.drums = [w for w in walls if isinstance(w, Drum)]
        self.plane_row = tuple(rows[k][0] for k, w in enumerate(walls) if isinstance(w, PlaneWall))
        self.drum_row = tuple(rows[k][0] for k, w in enumerate(walls) if isinstance(w, Drum))
        self.drum_end_row = tuple(rows[k][1] for k, w in enumerate(walls) if isinstance(w, Drum))
        self.n_planes = len(self.planes)
        self.n_drums = len(self.drums)
        # the turning planes' motion (a Turning of the planes with an axis, made before the
        # group); plane_turn[w]: plane w's index in it, or -1 (static)
        self.turning_planes = plane_motion
        self.plane_turn = tuple(int(np.cumsum([p.turns for p in self.planes])[w] - 1) if p.turns else -1
                                for w, p in enumerate(self.planes))
        # the planes in runs (lo, hi), in order: consecutive static planes with one coefficient
        # row make one run (their loads a run-time loop in forces/wall_loads.py), any other
        # plane a run of its own
        runs = []
        for w in range(self.n_planes):
            joins = (runs and self.plane_turn[w] < 0 and self.plane_turn[w - 1] < 0
                     and self.plane_row[w] == self.plane_row[w - 1])
            if joins:
                runs[-1] = (runs[-1][0], w + 1)
            else:
                runs.append((w, w + 1))
        self.plane_runs = tuple(runs)
        # surface slots: planes first, then 3 (or 1) per drum
        self.drum_slot = []
        slot = self.n_planes
        for d in self.drums:
            self.drum_slot.append(slot)
            slot += d.n_surfaces
        self.n_surfaces = slot
        self.drum_end_walls = tuple(d.end_walls for d in self.drums)
        # the wall parameters live in a tree of their own: on Vulkan a host write to a struct
        # field has overwritten the next field of its tree (here: the contact histories)
        self._params = FieldGroup() if self.planes or self.drums else None
        self.plane = self._params.struct({"point": vec, "normal": vec}, (self.n_planes,)) if self.planes else None
        self.drum = self._params.struct({"center": vec, "axis": vec, "radius": real, "half_length": real,
                                         "omega": real}, (self.n_drums,)) if self.drums else None
        if self.planes or self.drums:
            self._params.finalize()
        shape = (n_particles, self.n_surfaces)
        has = self.n_surfaces > 0
        self.xi_t = group.vector(real, shape) if has and effects.tangential else None
        self.theta_r = group.vector(real, shape) if has and effects.rolling_history else None
        self.theta_tw = group.scalar(real, shape) if has and effects.twisting_history else None

    @property
    def parameters(self):
        """The field group of the planes' and drums' parameters (None without either)."""
        return self._params

    def load(self, origin=(0.0, 0.0, 0.0)):
        """Write the wall parameters into the fields (after the group is finalised),
        positions relative to the simulation's ``origin``. Whole fields are copied from
        numpy."""
        o = np.array(origin, dtype=np.float64)
        dtype = self._dtype
        values = []
        if self.planes:
            values.append((self.plane, {"point": (np.array([w.point for w in self.planes]) - o).astype(dtype),
                                        "normal": np.array([w.normal for w in self.planes], dtype=dtype)}))
        if self.drums:
            values.append((self.drum, {
                "center": (np.array([d.center for d in self.drums]) - o).astype(dtype),
                "axis": np.array([d.axis for d in self.drums], dtype=dtype),
                "radius": np.array([d.radius for d in self.drums], dtype=dtype),
                "half_length": np.array([0.5 * d.length for d in self.drums], dtype=dtype),
                "omega": np.array([d.angular_velocity for d in self.drums], dtype=dtype)}))
        host_copies.write(values)

    def set_omega(self, k: int, omega: float):
        """Angular velocity [rad/s] of drum k."""
        (values,) = host_copies.read([self.drum])
        values["omega"][k] = omega
        host_copies.write([(self.drum, values)])
