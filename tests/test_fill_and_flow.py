"""Filling without overlap, and the flow numbers against geometry derived here."""
import dataclasses
import math

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.analysis.flow import angle_of_repose, froude_number
from taichi_dem.scenes.fill import fill_drum, grains_for_fill, radii


@pytest.mark.parametrize("end_walls, spread", [(True, 0.0), (False, 0.3)])
def test_fill_is_inside_the_drum_without_overlap_and_reproducible(end_walls, spread):
    drum12 = td.Drum(center=(1.0, 2.0, 3.0), axis=(0, 1, 0), radius=0.02, length=0.012, end_walls=end_walls)
    # a settled random packing is 60 % solid: 0.3 x pi (20 mm)^2 x 12 mm x 0.60 of 1 mm
    # spheres (4/3 pi mm^3 each) = 0.18 x 400 x 12 / (4/3) = 648; half the radius, 8 x as many
    assert grains_for_fill(drum12, 1e-3, 0.3) == 648
    assert grains_for_fill(drum12, 0.5e-3, 0.3) == 8 * 648
    # a periodic axis holds whole layers of the filling lattice (spacing 2.04 R_max), none across
    # the seam: with R_max = 1.3 mm, 16 mm takes 6 layers where 12 mm takes only 4
    drum = drum12 if end_walls else dataclasses.replace(drum12, length=0.016)
    n = grains_for_fill(drum, 1e-3, 0.3)
    r = radii(n, 1e-3, spread, seed=4)
    p = fill_drum(drum, r, seed=4)
    np.testing.assert_array_equal(p, fill_drum(drum, radii(n, 1e-3, spread, seed=4), seed=4))
    assert not np.array_equal(p, fill_drum(drum, r, seed=5))
    rel = p - np.asarray(drum.center)
    radial = np.hypot(rel[:, 0], rel[:, 2])
    assert np.all(radial + r < drum.radius)
    if end_walls:
        assert np.all(np.abs(rel[:, 1]) + r < drum.length / 2)
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    gap = d - (r[:, None] + r[None])
    np.fill_diagonal(gap, 1.0)
    assert gap.min() > 0
    # filled from the bottom up: the lowest grain sits on the shell, most lie below the axis
    assert rel[:, 2].min() < -drum.radius + r.max() + 2.04 * r.max()      # within one lattice spacing
    assert np.mean(rel[:, 2] < 0) > 0.5


def test_overfull_drum_and_bad_fill_are_refused():
    drum = td.Drum(axis=(0, 1, 0), radius=0.01, length=0.004)
    with pytest.raises(ValueError, match="fill_fraction must be in"):
        grains_for_fill(drum, 1e-3, 1.2)
    with pytest.raises(ValueError, match="do not fit in the drum"):
        fill_drum(drum, np.full(500, 1e-3))


@pytest.mark.parametrize("angle", [0.0, 12.0, 35.0])
@pytest.mark.parametrize("omega", [3.0, -3.0])
def test_angle_of_repose_of_a_bed_with_a_known_free_surface(angle, omega):
    """Grains on a lattice below the plane v = -s tan(angle) h (s the sign of the
    rotation: the bed is higher on the side the drum lifts) measure that angle."""
    drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.025, length=0.01)
    r = 5e-4
    s = 1.0 if omega > 0 else -1.0
    g = np.arange(-0.024, 0.024, 2 * r)
    hh, vv = np.meshgrid(g, g, indexing="ij")
    keep = (hh**2 + vv**2 < 0.024**2) & (vv + r <= -s * math.tan(math.radians(angle)) * hh + 1e-12)
    pos = np.stack([hh[keep], np.zeros(keep.sum()), vv[keep]], axis=1)
    measured = angle_of_repose(pos, r, drum, omega)
    assert measured == pytest.approx(angle, abs=1.5)


def test_froude_number():
    drum = td.Drum(radius=0.025)
    omega = 30 * 2 * math.pi / 60
    assert froude_number(drum, omega) == pytest.approx(omega**2 * 0.025 / 9.81, rel=1e-12)
