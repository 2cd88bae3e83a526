"""The drum fill starts without overlap, with end walls or along a periodic axis
(grains against the periodic images of the others), checked independently here."""
import math
import warnings

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.scenes.fill import fill_drum, grains_for_fill, radii

GRAVITY = (0.0, 0.0, -9.81)


def worst_overlap(position, radius, axis, period=None, chunk=512):
    """Largest overlap of any pair over the smaller radius (negative: the smallest gap),
    and the number of pairs over 1 %; separations along ``axis`` by the minimum image
    when ``period`` is given. Brute force over all pairs, in chunks of rows."""
    axis = np.asarray(axis, float)
    worst, over = -math.inf, 0
    n = len(position)
    for a in range(0, n, chunk):
        d = position[a:a + chunk, None, :] - position[None, :, :]
        if period is not None:
            along = d @ axis
            d = d - (period * np.round(along / period))[..., None] * axis
        dist = np.linalg.norm(d, axis=-1)
        ri, rj = radius[a:a + chunk, None], radius[None, :]
        ratio = (ri + rj - dist) / np.minimum(ri, rj)
        i = np.arange(a, min(a + chunk, n))
        ratio[i - a, i] = -math.inf                                  # not with itself
        worst = max(worst, float(ratio.max()))
        over += int((ratio > 0.01).sum())
    return worst, over // 2


def scene_fill(length, periodic, spread, seed=0, fill=0.33, axis=(0.0, 1.0, 0.0)):
    """What scenes/drum.py builds: a 25 mm drum, R = 1 mm grains; a periodic drum is a
    Drum without end walls whose length is the period."""
    drum = td.Drum(center=(0.0, 0.0, 0.0), axis=axis, radius=0.025, length=length,
                   angular_velocity=0.0, end_walls=not periodic)
    r = radii(grains_for_fill(drum, 1e-3, fill), 1e-3, spread, seed=seed)
    return drum, r, fill_drum(drum, r, GRAVITY, seed=seed)


@pytest.mark.parametrize("length", [0.010, 0.020, 0.040])
@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("spread", [0.0, 0.2])
def test_drum_fill_starts_without_overlap(length, periodic, spread):
    drum, r, p = scene_fill(length, periodic, spread)
    n = grains_for_fill(drum, 1e-3, 0.33)
    assert p.shape == (n, 3) and len(r) == n                        # every grain asked for is placed
    worst, over = worst_overlap(p, r, drum.axis, period=length if periodic else None)
    assert over == 0, f"{over} pairs overlap by more than 1 % (worst {worst:.1%})"
    assert worst < 0.0                                              # in fact no pair touches
    rel = p - np.asarray(drum.center)
    along = rel @ np.asarray(drum.axis)
    radial = np.linalg.norm(rel - along[:, None] * np.asarray(drum.axis), axis=1)
    assert np.all(radial + r < drum.radius)                          # clear of the shell
    if periodic:
        assert np.all((along >= -length / 2) & (along < length / 2))  # inside the periodic box
    else:
        assert np.all(np.abs(along) + r < length / 2)                 # clear of the end walls


def test_periodic_layers_are_spread_evenly_over_the_period():
    """The regression: the layers used to start at -L/2 with the lattice spacing s and
    stop s/2 short of +L/2, so the last layer and the image of the first could be only
    s/2 apart (10 mm, R = 1 mm: 1.84 mm between centres, a 17.8 % overlap)."""
    for length in (0.010, 0.0123, 0.020, 0.040):
        drum, r, p = scene_fill(length, True, 0.0, fill=0.2)
        z = np.sort(p[:, 1])                                          # jitter is 1e-5 m
        layers = np.array([c.mean() for c in np.split(z, np.nonzero(np.diff(z) > 1e-4)[0] + 1)])
        s = 2.04 * r.max()
        m = int(math.floor(length / s))
        assert len(layers) == m
        gaps = np.diff(np.concatenate([layers, [layers[0] + length]]))
        np.testing.assert_allclose(gaps, length / m, atol=3e-5)       # incl. across the boundary
        assert gaps.min() >= s - 3e-5


@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 0.6, 0.8)])
def test_periodic_fill_is_clear_of_its_images_for_any_axis(axis):
    drum, r, p = scene_fill(0.014, True, 0.2, seed=7, axis=axis)
    worst, over = worst_overlap(p, r, drum.axis, period=0.014)
    assert over == 0 and worst < 0.0


def test_too_short_a_period_is_refused():
    drum = td.Drum(axis=(0, 1, 0), radius=0.025, length=0.002, end_walls=False)
    with pytest.raises(ValueError, match="too short"):
        fill_drum(drum, np.full(10, 1e-3))


def test_periodic_drum_scene_starts_without_the_overlap_warning():
    """End to end: the simulation's own start-up check (minimum image on the periodic box)."""
    from taichi_dem.scenes import drum as scene
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim, _, _, _ = scene.build(scene.DrumOptions(periodic=True, quiet=True))
        sim.step(1)
    assert not [w for w in caught if "start overlapping" in str(w.message)]
