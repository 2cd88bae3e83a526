"""Bed inclination measures of analysis.flow against synthetic beds of known angle,
and block-average standard errors against their closed forms."""
import math
import time
import warnings

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.analysis import flow

R = 1e-3                      # grain radius [m]
RD = 0.025                    # drum radius [m]
GRAVITY = (0.0, 0.0, -9.81)   # with the axis along y: h = x, v = z


def bed(angle, omega, rng, length=0.02, level=-0.006, wall_extra=10.0, shell=True, flying=5,
        end_walls=True, jitter=0.0, spread=0.0):
    """One snapshot (positions (N, 3), radii (N,)) of a bed with a flat free surface.

    Grains on a cubic lattice of spacing 2R (a random offset per snapshot, so that
    snapshots average to a smooth bed) fill the part of the drum below the plane
    ``v + R <= level - s tan(angle) h`` (``s`` the sign of the rotation: the bed is higher
    on the side the drum lifts). Planted on top, all of which the surface method must
    ignore: (1) within two diameters of each end wall the surface is ``wall_extra``
    degrees steeper; (2) ``shell``: one layer of grains lifted along the rising shell,
    12 mm above the surface; (3) ``flying`` grains in flight 4-10 mm above the centre.
    ``jitter`` moves each grain by up to that many radii per axis; ``spread`` draws the
    radii in R (1 +- spread).
    """
    s = 1.0 if omega >= 0 else -1.0
    sp = 2 * R
    off = rng.uniform(0, sp, 3)
    u = np.arange(-RD, RD, sp)
    h, v = (a.ravel() for a in np.meshgrid(u + off[0], u + off[1], indexing="ij"))
    half = length / 2
    z = np.arange(-half + R, half - R + 1e-12, sp) if end_walls else np.arange(-half, half, sp) + off[2]
    H, V, Z = np.repeat(h, len(z)), np.repeat(v, len(z)), np.tile(z, len(h))
    rho = np.hypot(H, V)
    inside = rho <= RD - R
    near_wall = (half - np.abs(Z) < 4 * R) if end_walls else np.zeros(len(Z), bool)
    tan = np.tan(np.radians(np.where(near_wall, angle + wall_extra, angle)))
    surface = level - s * tan * H
    keep = inside & (V + R <= surface)
    if shell:
        keep |= inside & (rho > RD - R - sp) & (s * H < 0) & (V > surface) & (V < surface + 0.012)
    pos = np.stack([H[keep], Z[keep], V[keep]], axis=1)
    if flying:
        pos = np.vstack([pos, np.stack([rng.uniform(-0.008, 0.008, flying),
                                        rng.uniform(-half + R, half - R, flying),
                                        level + rng.uniform(0.004, 0.01, flying)], axis=1)])
    pos = pos + jitter * R * rng.uniform(-1, 1, pos.shape)
    radius = R * (1 + spread * rng.uniform(-1, 1, len(pos)))
    return pos, radius


def drum(length=0.02, end_walls=True):
    return td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=RD, length=length, end_walls=end_walls)


def accumulate(angle, omega, snapshots=20, seed=0, drum_kw=None, acc_kw=None, **bed_kw):
    d = drum(**(drum_kw or {}))
    acc = flow.SurfaceAccumulator(d, GRAVITY, omega, R, **(acc_kw or {}))
    rng = np.random.default_rng(seed)
    snaps = []
    for _ in range(snapshots):
        p, r = bed(angle, omega, rng, length=d.length, end_walls=d.end_walls, **bed_kw)
        acc.add(p, r)
        snaps.append((p, r))
    return acc, d, snaps


TOL = 0.75   # degrees: a 2-degree error fails every check


@pytest.mark.parametrize("angle", [0.0, 20.0, 35.0])
@pytest.mark.parametrize("omega", [3.0, -3.0])
def test_surface_angle_ignores_end_walls_lifted_and_flying_grains(angle, omega):
    acc, d, snaps = accumulate(angle, omega)
    assert acc.angle() == pytest.approx(angle, abs=TOL)
    # the planted grains matter: the whole-width highest-grain estimate is fooled by them
    old = np.mean([flow.angle_of_repose(p, r, d, omega, GRAVITY) for p, r in snaps])
    assert abs(old - angle) > 2.0
    # the iso-line points lie on the planted surface (the lattice top sits R below the plane
    # on average, then the half-bulk crossing): a flat line, no lifted grains in it
    h, v, (a, b) = acc.surface_profile()
    central = np.abs(h - h.mean()) < 0.3 * (h.max() - h.min())
    assert np.abs(v[central] - (a * h[central] + b)).max() < 0.6 * R


@pytest.mark.parametrize("angle, level", [(20.0, -0.012), (30.0, 0.0), (35.0, 0.006)])
def test_surface_angle_of_a_disordered_polydisperse_bed(angle, level):
    acc, _, _ = accumulate(angle, 2.0, snapshots=30, seed=3, jitter=0.4, spread=0.2, level=level)
    assert acc.angle() == pytest.approx(angle, abs=TOL)


def test_plain_function_is_the_accumulator_and_sign_follows_the_rotation():
    rng = np.random.default_rng(5)
    d = drum()
    snaps = [bed(25.0, 1.0, rng) for _ in range(8)]
    acc = flow.SurfaceAccumulator(d, GRAVITY, 1.0, R)
    for p, r in snaps:
        acc.add(p, r)
    positions, radii = [p for p, _ in snaps], [r for _, r in snaps]
    assert flow.surface_angle(positions, radii, d, 1.0, GRAVITY, grain_radius=R) == acc.angle()
    assert flow.principal_angle(positions, radii, d, 1.0, GRAVITY, grain_radius=R) == acc.principal_angle()
    # the same bed seen with the drum turning the other way leans the "wrong" way
    assert flow.surface_angle(positions, radii, d, -1.0, GRAVITY, grain_radius=R) == pytest.approx(-acc.angle())
    # a drum at rest takes the positive sense
    assert flow.surface_angle(positions, radii, d, 0.0, GRAVITY, grain_radius=R) == acc.angle()
    one = flow.surface_angle(snaps[0][0], snaps[0][1], d, 1.0, GRAVITY)
    assert one == pytest.approx(25.0, abs=1.5)          # a single snapshot, still close


@pytest.mark.parametrize("angle", [20.0, 35.0])
@pytest.mark.parametrize("omega", [3.0, -3.0])
@pytest.mark.parametrize("level", [-0.012, 0.0, 0.006])
def test_principal_axis_angle_of_a_bed_without_lifted_grains(angle, omega, level):
    """The bed is a circular segment: its major axis is parallel to the chord at any fill.
    End-wall grains are left out; a few grains in flight hardly move it."""
    acc, _, _ = accumulate(angle, omega, snapshots=20, level=level, shell=False)
    assert acc.principal_angle() == pytest.approx(angle, abs=TOL)
    assert np.mean(acc.principal_series) == pytest.approx(angle, abs=TOL)


def test_principal_axis_is_pulled_by_grains_lifted_along_the_shell():
    """What the docstring warns of: unlike the surface, the second moment counts every grain."""
    acc, _, _ = accumulate(30.0, 3.0, snapshots=10)
    assert acc.angle() == pytest.approx(30.0, abs=TOL)
    assert acc.principal_angle() > 32.0


@pytest.mark.parametrize("omega", [3.0, -3.0])
def test_slice_angles_show_a_planted_end_wall_steepening(omega):
    acc, _, _ = accumulate(25.0, omega, snapshots=20)          # 20 mm: five slices of 4 mm
    z, a = acc.slice_angles()
    np.testing.assert_allclose(z, [-0.008, -0.004, 0.0, 0.004, 0.008], atol=1e-12)
    np.testing.assert_allclose(a[[0, -1]], 35.0, atol=TOL)
    np.testing.assert_allclose(a[1:-1], 25.0, atol=TOL)
    z, a = flow.slice_angles(*zip(*[bed(25.0, omega, np.random.default_rng(k)) for k in range(20)]),
                             drum(), omega, GRAVITY, grain_radius=R, slice_width=0.01)
    assert len(z) == 2 and np.all(a > 27.0)                      # two slices of 10 mm, both near a wall


def test_periodic_drum_excludes_nothing_and_wraps_the_axis():
    acc, d, snaps = accumulate(25.0, 3.0, snapshots=15, drum_kw=dict(end_walls=False))
    assert acc.wall_margin == 0.0 and acc.interior_length == d.length
    assert acc.angle() == pytest.approx(25.0, abs=TOL)
    z, a = acc.slice_angles()
    np.testing.assert_allclose(a, 25.0, atol=TOL)             # no walls: no steepening
    # positions one period away (unwrapped) give the same numbers
    shifted = flow.SurfaceAccumulator(d, GRAVITY, 3.0, R)
    for p, r in snaps:
        shifted.add(p + np.array([0.0, d.length, 0.0]) * (p[:, 1:2] < 0), r)
    assert shifted.angle() == pytest.approx(acc.angle(), abs=1e-9)
    np.testing.assert_allclose(shifted.slice_angles()[1], a, atol=1e-9)


def test_chunks_bound_memory_and_keep_the_average():
    few, _, _ = accumulate(30.0, 3.0, snapshots=70, acc_kw=dict(max_chunks=64))
    many, _, _ = accumulate(30.0, 3.0, snapshots=70, acc_kw=dict(max_chunks=4))
    assert len(many._chunks) <= 4 and many.count == 70
    assert many.angle() == pytest.approx(few.angle(), abs=1e-9)
    assert many.principal_angle() == pytest.approx(few.principal_angle(), abs=1e-9)
    blocks = few.block_average(10)
    assert blocks.n_blocks == 10 and blocks.block_length == 7
    assert blocks.mean == pytest.approx(30.0, abs=TOL) and 0 < blocks.se < 0.3
    p = few.block_average(5, method="principal")
    assert p.n_blocks == 5 and np.isfinite(p.se)
    assert many.block_average(10).n_blocks == len(many._chunks) == 3   # 32 + 32 + 6: a block per chunk
    with pytest.raises(ValueError, match="method"):
        few.block_average(5, method="highest")


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="wall_margin"):
        flow.SurfaceAccumulator(drum(length=0.008), GRAVITY, 1.0, R, wall_margin=4 * R)   # 4 mm margins eat 8 mm
    short = flow.SurfaceAccumulator(drum(length=0.008), GRAVITY, 1.0, R)   # the default shrinks to length / 4
    assert short.wall_margin == pytest.approx(0.002) and short.interior_length == pytest.approx(0.004)
    with pytest.raises(ValueError, match="central"):
        flow.SurfaceAccumulator(drum(), GRAVITY, 1.0, R, central=0.0)
    with pytest.raises(ValueError, match="no snapshot"):
        flow.SurfaceAccumulator(drum(), GRAVITY, 1.0, R).angle()


def test_a_1000_grain_snapshot_is_added_in_under_5_ms():
    rng = np.random.default_rng(0)
    p, r = bed(30.0, 3.0, rng, length=0.012, level=0.0, shell=False, flying=0)
    p, r = p[:1000], r[:1000]
    assert len(p) == 1000
    acc = flow.SurfaceAccumulator(drum(length=0.012), GRAVITY, 3.0, R)
    best = math.inf
    for _ in range(20):
        t0 = time.perf_counter()
        acc.add(p, r)
        best = min(best, time.perf_counter() - t0)
    assert best < 5e-3
    t0 = time.perf_counter()
    acc.angle(), acc.principal_angle(), acc.slice_angles()
    assert time.perf_counter() - t0 < 0.1


# ----------------------------------------------------------------------------------------------
# block averages


def ar1(phi, n, replicas, rng):
    """``replicas`` stationary AR(1) series x_t = phi x_{t-1} + e_t, e ~ N(0, 1)."""
    x = np.empty((replicas, n))
    x[:, 0] = rng.normal(size=replicas) / math.sqrt(1 - phi**2)
    e = rng.normal(size=(replicas, n))
    for t in range(1, n):
        x[:, t] = phi * x[:, t - 1] + e[:, t]
    return x


def var_of_mean(phi, k):
    """Closed form: variance of the mean of k consecutive values of that AR(1) series,
    sigma^2 / k^2 [k + 2 sum_j (k - j) phi^j], sigma^2 = 1 / (1 - phi^2)."""
    j = np.arange(1, k)
    return (k + 2 * np.sum((k - j) * phi**j)) / (k**2 * (1 - phi**2))


def expected_se2(phi, m, b):
    """Closed form: expectation of the block estimator's SE^2 with m blocks of b:
    E[s^2 / m] = (Var(block mean) - Var(mean of all)) / (m - 1)."""
    return (var_of_mean(phi, b) - var_of_mean(phi, m * b)) / (m - 1)


def test_block_average_of_an_iid_series():
    rng = np.random.default_rng(1)
    x = rng.normal(2.0, 3.0, size=(500, 1000))
    results = [flow.block_average(row, n_blocks=10) for row in x]
    assert all(r.n_blocks == 10 and r.block_length == 100 for r in results)
    np.testing.assert_allclose([r.mean for r in results], x.mean(axis=1), rtol=1e-12)
    se2 = np.mean([r.se**2 for r in results])
    assert se2 == pytest.approx(9.0 / 1000, rel=0.08)         # sigma^2 / n; sd of this mean: 2.1 %


def test_block_average_of_an_ar1_series_with_fixed_blocks():
    phi, n, m = 0.9, 20000, 10
    x = ar1(phi, n, 300, np.random.default_rng(2))
    se2 = np.mean([flow.block_average(row, n_blocks=m).se ** 2 for row in x])
    assert se2 == pytest.approx(expected_se2(phi, m, n // m), rel=0.08)   # sd 2.7 %
    assert se2 == pytest.approx(var_of_mean(phi, n), rel=0.10)             # the truth: 19x the iid value
    assert var_of_mean(phi, n) > 15 / ((1 - phi**2) * n)


def test_block_average_chooses_ten_correlation_times_per_block():
    phi, n = 0.8, 20000
    x = ar1(phi, n, 100, np.random.default_rng(3))
    tau = (1 + phi) / (2 * (1 - phi))                                      # 4.5 samples
    taus = np.array([flow.autocorrelation_time(row) for row in x])
    assert taus.mean() == pytest.approx(tau, rel=0.1)
    results = [flow.block_average(row) for row in x]
    for r, t in zip(results, taus):
        assert r.block_length == math.ceil(10 * t) and r.n_blocks == n // r.block_length
    se2 = np.mean([r.se**2 / expected_se2(phi, r.n_blocks, r.block_length) for r in results])
    assert se2 == pytest.approx(1.0, rel=0.08)
    se = math.sqrt(np.mean([r.se**2 for r in results]))
    assert se == pytest.approx(math.sqrt(var_of_mean(phi, n)), rel=0.08)     # ~5 % low by design
    # an uncorrelated series: tau = 1/2, blocks of 5
    white = np.random.default_rng(4).normal(size=5000)
    assert flow.autocorrelation_time(white) == pytest.approx(0.5, abs=0.1)
    assert flow.block_average(white).block_length <= 6


def test_block_average_edge_cases():
    assert flow.block_average([1.0, np.nan, 3.0, 5.0, np.nan, 7.0], n_blocks=2) == (4.0, 2.0, 2, 2)
    r = flow.block_average([1.0, 2.0, 3.0], n_blocks=10)        # no more blocks than values
    assert r.n_blocks == 3 and r.block_length == 1
    r = flow.block_average([4.0], n_blocks=5)
    assert r.mean == 4.0 and math.isnan(r.se)
    assert math.isnan(flow.block_average([]).mean)
    slow = ar1(0.99, 300, 1, np.random.default_rng(5))[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = flow.block_average(slow)
    assert r.n_blocks < 5 and any("standard error is rough" in str(w.message) for w in caught)
    with pytest.raises(ValueError, match="n_blocks"):
        flow.block_average([1.0, 2.0], n_blocks=0)
