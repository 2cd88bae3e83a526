"""Hard cases that must stay numerically stable; each asserts finiteness and a bound."""
import math

import numpy as np
import pytest

import taichi_dem as td
from helpers import fitted_acceleration, touching_pairs
from taichi_dem.analysis.collision import head_on
from taichi_dem.scenes.fill import fill_drum, grains_for_fill, radii

G = 9.81
TABLE1 = td.Material()


def test_high_speed_head_on_impact_stays_finite_and_keeps_its_restitution():
    mat = td.Material()
    res = head_on(mat, td.Effects(limit_damping=False), speed=10.0)
    assert res.max_overlap > 0.2 * mat.radius                   # 23 % of R
    assert np.all(np.isfinite(res.velocity_after))
    # 1 - e = 6.8e-3 from the closed form (two equal grains, m* = m / 2), to 1 %
    m_star = 0.5 * 4 / 3 * math.pi * mat.density * mat.radius**3
    zeta = mat.gamma_n / (2 * math.sqrt(m_star * mat.k_n))
    e = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert 1 - res.restitution == pytest.approx(1 - e, rel=1e-2)


def test_coincident_grains_get_a_defined_normal_and_separate():
    mat = td.Material()
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50))
    sim.add_particles([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    with pytest.warns(UserWarning, match="start overlapping"):
        sim.step(300)
    s = sim.snapshot()
    assert np.all(np.isfinite(s["position"])) and np.all(np.isfinite(s["velocity"]))
    # the normal of coincident centres is +z from the higher index to the lower one
    assert s["position"][0, 2] > s["position"][1, 2] + 2 * mat.radius
    assert np.all(s["position"][:, :2] == 0)
    np.testing.assert_allclose(s["velocity"].sum(axis=0), 0, atol=1e-12)


def test_grains_too_close_for_the_inverse_square_distance_stay_finite_and_separate():
    """1e-160 m apart: |d|^2 = 1e-320 is below the smallest normal f64. Where such numbers
    are kept (CUDA), its inverse is infinite (as is any above f32's largest, which is where
    Taichi's isinf, testing in f32, says so), so the histories are turned about the unit
    normal, not about d / |d|^2 (NaN); where they read as zero (Taichi on x86 and on
    lavapipe), the grains part as coincident ones do."""
    mat = td.Material()
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50))
    sim.add_particles([[0.0, 0.0, 0.0], [1e-160, 0.0, 0.0]])
    with pytest.warns(UserWarning, match="start overlapping"):
        sim.step(300)
    s = sim.snapshot()
    assert np.all(np.isfinite(s["position"])) and np.all(np.isfinite(s["velocity"]))
    assert np.linalg.norm(s["position"][0] - s["position"][1]) > 2 * mat.radius
    np.testing.assert_allclose(s["velocity"].sum(axis=0), 0, atol=1e-12)


def test_exactly_touching_grains_feel_no_force():
    mat = td.Material()
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50))
    sim.add_particles([[0.0, 0.0, 0.0], [2 * mat.radius, 0.0, 0.0]])
    sim.step(10)
    s = sim.snapshot()
    assert np.all(s["velocity"] == 0) and np.all(s["force"] == 0)


@pytest.mark.filterwarnings("ignore:1 pairs of grains start overlapping")
def test_zero_tangential_motion_gives_a_purely_normal_force():
    mat = td.Material()
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50))
    sim.add_particles([[0.0, 0.0, 0.0], [1.99e-3, 0.0, 0.0]])     # 10 um overlap, no motion
    sim.step(1)
    f = sim.snapshot()["force"]
    assert np.all(np.isfinite(f)) and f[0, 0] < 0
    assert np.all(f[:, 1:] == 0)


def grain_resting_on_a_plane(velocity, angular_velocity, material=None, effects=None):
    """One grain at its resting height on the plane z = 0 (overlap m g / k_n, computed
    here), all effects on unless told, at 0.97 x the stability bound of Table 1."""
    mat = TABLE1 if material is None else material
    fx = td.Effects(gravity=(0, 0, -G)) if effects is None else effects
    sim = td.Simulation(mat, fx, dt=0.97 * td.critical_dt(TABLE1, fx))
    sim.add_wall(td.PlaneWall())
    m = 4 / 3 * math.pi * TABLE1.density * TABLE1.radius**3
    z_rest = TABLE1.radius - m * G / TABLE1.k_n
    sim.add_particles([[0, 0, z_rest]], velocity=[velocity], angular_velocity=[angular_velocity])
    sim.build()
    return sim, m, z_rest


@pytest.mark.parametrize("mode", ["normal", "tangential"])
def test_contact_oscillation_decays_at_its_dashpot_rate_just_under_the_stability_bound(mode):
    """A grain on the plane, in permanent contact and in stick, rings in one mode at 0.97 x
    the bound: h w = 0.94 (normal) or 1.37 (tangential). Each mode is x'' = -(k x + gamma x')
    / m_e, and symplectic Euler steps it with a matrix M of determinant d = 1 - h gamma / m_e;
    solving M^T A M = d A gives a quadratic form H (its shadow energy, relative to rest)
    with H(M s) = d H(s) exactly: H after n steps is d^n H_0 whatever the phase, while the
    plain energy swings by up to h w / 2 about it.

    normal: x = z - z_rest, force from x_n and v_n, then v, then x:
        M = [[1 - h^2 w^2, h d], [-h w^2, d]],  H = k x^2/2 + m d v^2/2 - (h k - gamma) x v/2.
    tangential (rolling off, so the slip u = v_x - R omega_y is one mode of mass
    m_e = 1 / (1/m + R^2/I) = 2m/7; xi += u dt first, then the force, then u):
        M = [[1, h], [-h w^2, 1 - h^2 w^2 - h gamma/m_e]],
        H = k xi^2/2 + m_e u^2/2 + (h k + gamma) xi u/2."""
    r = TABLE1.radius
    if mode == "normal":
        sim, m, z_rest = grain_resting_on_a_plane([0.0, 0.0, 1.5e-4], [0.0, 0.0, 0.0])
        k, gamma, m_e = TABLE1.k_n, TABLE1.gamma_n, m
    else:
        sim, m, z_rest = grain_resting_on_a_plane([1e-4, 0.0, 0.0], [0.0, 0.0, 0.0],
                                                  effects=td.Effects(gravity=(0, 0, -G), rolling=None))
        k, gamma, m_e = TABLE1.k_t, TABLE1.gamma_t, 1 / (1 / m + r**2 / (0.4 * m * r**2))
    h = sim.dt
    d = 1 - h * gamma / m_e

    def shadow_energy():
        s = sim.snapshot()
        assert r - s["position"][0, 2] > 0.3 * m * G / TABLE1.k_n                      # in contact
        if mode == "normal":
            x, v = s["position"][0, 2] - z_rest, s["velocity"][0, 2]
            return 0.5 * k * x**2 + 0.5 * m * d * v**2 - 0.5 * (h * k - gamma) * x * v
        xi = sim._wall_set.xi_t.to_numpy()[0, 0, 0]
        assert abs(k * xi) < 0.5 * TABLE1.mu * m * G                                   # in stick
        u = s["velocity"][0, 0] - r * s["angular_velocity"][0, 1]
        return 0.5 * k * xi**2 + 0.5 * m_e * u**2 + 0.5 * (h * k + gamma) * xi * u

    h0 = shadow_energy()
    steps = 0
    for chunk in [1, 2, 3, 7, 50, 137, 300]:        # 500 steps: H falls to 23 % (normal), 0.6 % (tangential)
        sim.step(chunk)
        steps += chunk
        assert shadow_energy() / h0 == pytest.approx(d**steps, rel=1e-6), steps
    if mode == "normal":         # no tangential motion: the tangential and rolling springs never moved
        assert np.all(sim._wall_set.xi_t.to_numpy() == 0) and np.all(sim._wall_set.theta_r.to_numpy() == 0)


def test_energy_of_a_kicked_spinning_grain_never_grows_just_under_the_stability_bound():
    """A grain on the plane, kicked sideways and spinning, stays in contact (no bounce) and
    slides, then rolls to rest, for 20 000 steps at 0.97 x the bound. Its energy relative to
    rest (kinetic + m g (z - z_rest) + k_n (delta^2 - delta_rest^2) / 2 + k_t xi_t^2 / 2)
    never grows from one sample to the next; the friction and rolling torques oppose the
    motion throughout, so a sign error that feeds energy in fails at once.

    Not counted: k_r theta_r^2 / 2. Table 1's rolling dashpot alone exceeds the rolling cap
    mu_r m g R once |omega| > mu_r m g R / gamma_r = 0.5 rad/s; while slipping the reset
    theta_r = -(tau_r + gamma_r omega) / k_r then holds about -gamma_r omega / k_r, which is
    no stored energy (the torque applied is the cap, and it never comes back).
    Not bouncing on purpose: at h w_n = 0.94 the restitution of one bounce depends on where
    between two steps the contact begins (0.92 to 1.08, a first-order error of the contact
    onset), so a bouncing grain's energy random-walks."""
    sim, m, z_rest = grain_resting_on_a_plane([0.01, 0.0, 0.0], [2.0, 5.0, 1.0])
    inertia = 0.4 * m * TABLE1.radius**2
    delta_rest = m * G / TABLE1.k_n

    def energy():
        s = sim.snapshot()
        z = s["position"][0, 2]
        delta = max(TABLE1.radius - z, 0.0)
        assert delta > 0                                                   # never airborne
        xi = sim._wall_set.xi_t.to_numpy()[0, 0]
        return (0.5 * m * s["velocity"][0] @ s["velocity"][0]
                + 0.5 * inertia * s["angular_velocity"][0] @ s["angular_velocity"][0]
                + m * G * (z - z_rest) + 0.5 * TABLE1.k_n * (delta**2 - delta_rest**2)
                + 0.5 * TABLE1.k_t * xi @ xi)

    e0 = energy()
    energies = []
    for _ in range(200):
        sim.step(100)
        energies.append(energy())
    energies = np.array(energies)
    assert np.all(np.isfinite(energies))
    assert energies[0] < e0 and np.all(np.diff(energies) <= 1e-12 * e0)
    # at rest in the end, but for the free spin about the normal (no twisting law by default)
    assert energies[-1] <= 0.5 * inertia * 1.0**2 + 1e-6 * e0


def test_dt_just_over_the_bound_is_refused_before_running():
    mat = td.Material()
    with pytest.raises(ValueError, match="past the stability bound"):
        td.Simulation(mat, td.Effects(), dt=1.001 * td.critical_dt(mat, td.Effects()))


ANGLES = np.arange(0.0, 90.0, 1.0)


def test_oblique_grain_wall_impacts_never_gain_energy():
    """90 grains hit a plane at 0..89 degrees from its normal, with friction and rolling
    resistance, spaced apart so that each impact is alone."""
    mat = td.Material()
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50))
    sim.add_wall(td.PlaneWall())
    a = np.radians(ANGLES)
    speed = 0.5
    vel = speed * np.stack([np.sin(a), np.zeros_like(a), -np.cos(a)], axis=1)
    pos = np.stack([np.zeros_like(a), 5e-3 * np.arange(len(a)), np.full_like(a, mat.radius)], axis=1)
    pos -= 2.5 * sim.dt * vel
    spin = np.zeros_like(vel)
    spin[::3, 1] = 200.0                                            # some arrive spinning
    sim.add_particles(pos, velocity=vel, angular_velocity=spin)
    before = per_grain_energy(sim.snapshot(), mat)
    sim.step(int(3 * math.pi * math.sqrt(mat.mass() / mat.k_n) / sim.dt))
    after = per_grain_energy(sim.snapshot(), mat)
    assert np.all(sim.snapshot()["position"][:, 2] > mat.radius)   # all have left the wall
    assert np.all(after <= before * (1 + 1e-12)), ANGLES[after > before]


def test_oblique_grain_grain_impacts_never_gain_energy():
    """90 pairs: a grain strikes a resting one with impact angle 0..89 degrees."""
    mat = td.Material()
    sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50))
    a = np.radians(ANGLES)
    speed, r = 0.5, mat.radius
    y = 5e-3 * np.arange(len(a))
    strikers = np.stack([-2 * r * np.cos(a) - 3 * speed * sim.dt, y, 2 * r * np.sin(a) * (1 - 1e-9)], axis=1)
    targets = np.stack([np.zeros_like(a), y, np.zeros_like(a)], axis=1)
    vel = np.zeros((2 * len(a), 3))
    vel[: len(a), 0] = speed
    sim.add_particles(np.concatenate([strikers, targets]), velocity=vel)
    before = per_grain_energy(sim.snapshot(), mat)
    sim.step(int(3 * td.contact_time(mat) / sim.dt))
    after = per_grain_energy(sim.snapshot(), mat)
    pair_before = before[: len(a)] + before[len(a):]
    pair_after = after[: len(a)] + after[len(a):]
    assert np.all(pair_after <= pair_before * (1 + 1e-12)), ANGLES[pair_after > pair_before]
    assert np.all(after[len(a):][ANGLES < 85] > 0)                 # the targets were hit


def per_grain_energy(snap, mat):
    m, inertia = mat.mass(snap["radius"]), mat.inertia(snap["radius"])
    return 0.5 * m * np.sum(snap["velocity"] ** 2, 1) + 0.5 * inertia * np.sum(snap["angular_velocity"] ** 2, 1)


def test_hard_compressed_polydisperse_pile_loses_no_contact():
    """Radii 0.5-1.5 mm under 100 g in a periodic box: many contacts per grain, a pool
    started at capacity 1 that must grow, and every touching pair accounted for."""
    mat = td.Material()
    rng = np.random.default_rng(1)
    n, side = 300, 0.0155
    rad = rng.uniform(0.5e-3, 1.5e-3, n)
    m = 5                                                     # 25 a layer, 3.1 mm apart
    idx = np.stack(np.meshgrid(np.arange(m), np.arange(m), np.arange(n // m**2 + 1), indexing="ij"), -1).reshape(-1, 3)[:n]
    pos = (idx + 0.5) * side / m + rng.uniform(-0.04e-3, 0.04e-3, (n, 3))
    pos[:, 2] = 1.6e-3 + 3.1e-3 * idx[:, 2]
    vel = rng.normal(0.0, 0.1, (n, 3))
    fx = td.Effects(gravity=(0, 0, -100 * G))
    sim = td.Simulation(td.model.timestep.settling_material(mat), fx, dt=td.dt_fraction(mat, 30, radius=0.5e-3),
                        periodic={"x": (0, side), "y": (0, side)}, contacts_per_grain=1)
    sim.add_wall(td.PlaneWall())
    sim.add_particles(pos, velocity=vel, radius=rad)
    sim.step(20000)
    s = sim.snapshot()
    assert sim.pool.capacity > 1
    assert np.all(np.isfinite(s["force"])) and np.all(np.isfinite(s["position"]))
    pairs = touching_pairs(s["position"], s["radius"], box_length=np.array([side, side, 1e9]))
    assert sim.touching_pairs() == pairs
    d = s["position"][:, None] - s["position"][None]
    d[..., :2] -= side * np.round(d[..., :2] / side)
    touching = np.linalg.norm(d, axis=-1) < s["radius"][:, None] + s["radius"][None]
    np.fill_diagonal(touching, False)
    # big grains crowded by small ones: 4 starts (3 nudged by 1e-12 m) end with 10, 11, 11, 11 (sd 0.5): 3.5 sd above 9
    assert touching.sum(axis=1).max() >= 9
    assert np.all(s["position"][:, 2] > 0.9 * s["radius"])


def slope(theta):
    mat = td.Material()
    fx = td.Effects(gravity=(G * math.sin(theta), 0.0, -G * math.cos(theta)))
    sim = td.Simulation(mat, fx, dt=td.dt_fraction(mat, 20))
    sim.add_wall(td.PlaneWall())
    sim.add_particles([[0.0, 0.0, mat.radius - mat.mass() * G * math.cos(theta) / mat.k_n]])
    return sim, mat


def test_grain_on_a_slope_shallower_than_atan_mu_r_is_held_without_creep():
    """Held: the rolling spring gives elastically (R m g sin(theta) R / k_r = 2.6 um) and the
    overdamped rolling mode settles at rate w (zeta - sqrt(zeta^2 - 1)) = 121 /s; after that
    the grain does not move: each 0.072 s interval moves it far less than the one before."""
    sim, mat = slope(math.atan(0.5 * td.Material().mu_r))
    xs = []
    for _ in range(4):
        sim.step(20000)
        xs.append(sim.snapshot()["position"][0, 0])
    moves = np.abs(np.diff(xs))
    elastic = mat.radius * mat.mass() * G * math.sin(math.atan(0.5 * mat.mu_r)) * mat.radius / mat.k_r
    assert xs[-1] == pytest.approx(elastic, rel=0.05)
    assert moves[1] < 1e-2 * moves[0] + 1e-15 and moves[2] < 1e-13       # settled, no creep


def test_grain_on_a_slope_steeper_than_atan_mu_r_rolls_down_at_the_closed_form_rate():
    theta = math.atan(2 * td.Material().mu_r)
    sim, mat = slope(theta)
    sim.step(3000)
    accel = fitted_acceleration(sim, 30, 300)
    assert accel == pytest.approx(5 / 7 * G * (math.sin(theta) - mat.mu_r * math.cos(theta)), rel=0.02)


def test_rolling_spring_stays_capped_for_a_grain_spinning_against_a_drum():
    """The drum turns under a grain for 20 000 steps: omega_rel never stops, and the rolling
    spring stays at its slip value (|tau| + gamma_r |omega_rel|) / k_r instead of winding up."""
    mat = td.Material()
    omega = math.pi
    drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.025, length=0.01, angular_velocity=omega)
    sim = td.Simulation(mat, td.Effects(), dt=td.dt_fraction(mat, 20))
    sim.add_wall(drum)
    sim.add_particles([[0.0, 0.0, -(drum.radius - mat.radius + mat.mass() * G / mat.k_n)]])
    history = []
    for _ in range(40):
        sim.step(500)
        history.append(np.abs(sim._wall_set.theta_r.to_numpy()[0, 0]).max())
        s = sim.snapshot()
    w_rel = np.linalg.norm(s["angular_velocity"][0] - [0, omega, 0])
    bound = (mat.mu_r * 2 * mat.mass() * G * mat.radius + mat.gamma_r * 1.5 * w_rel) / mat.k_r
    assert max(history) < bound
    assert max(history[20:]) <= 1.01 * max(history[:20])


def test_polydisperse_bed_with_radius_ratio_one_to_five_is_stable():
    mat = td.Material()
    side = 0.02
    rng = np.random.default_rng(2)
    big = np.array([[x, y, 2.51e-3 + 6e-3 * k] for k in range(2) for x in (5e-3, 15e-3) for y in (5e-3, 15e-3)])
    g = np.arange(0.6e-3, side, 1.25e-3)
    small = np.stack(np.meshgrid(g, g, [12.1e-3, 13.35e-3], indexing="ij"), -1).reshape(-1, 3)
    small += rng.uniform(-0.05e-3, 0.05e-3, small.shape)
    rad = np.concatenate([np.full(len(big), 2.5e-3), np.full(len(small), 0.5e-3)])
    sim = td.Simulation(mat, td.Effects(), dt=td.dt_fraction(mat, 20, radius=0.5e-3),
                        periodic={"x": (0, side), "y": (0, side)})
    sim.add_wall(td.PlaneWall())
    sim.add_particles(np.concatenate([big, small]), radius=rad)
    top = np.concatenate([big, small])[:, 2].max()
    for _ in range(20):
        sim.step(1000)
        s = sim.snapshot()
        assert np.all(np.isfinite(s["velocity"]))
        assert np.all(s["position"][:, 2] > 0.9 * s["radius"])
        # no grain moves faster than a free fall from the top could make it (plus its start)
        assert np.linalg.norm(s["velocity"], axis=1).max() < 1.2 * math.sqrt(2 * G * top)
    assert sim.touching_pairs() > 0


def test_f32_far_from_the_origin_matches_f64(capsys):
    mat = td.Material()

    def run(precision, centre):
        drum = td.Drum(center=centre, axis=(0, 1, 0), radius=0.01, length=0.006, angular_velocity=math.pi)
        sim = td.Simulation(mat, td.Effects(), dt=td.dt_fraction(mat, 20), precision=precision)
        sim.add_wall(drum)
        sim.add_particles(fill_drum(drum, radii(60, mat.radius)))
        sim.step(3000)
        return sim.snapshot()["position"] - np.asarray(centre)

    reference = run("f64", (0.0, 0.0, 0.0))
    far = run("f32", (10.0, -4.0, 3.0))
    error = np.abs(far - reference).max()
    with capsys.disabled():
        print(f"\n  f32 drum at 10 m against f64 at the origin, 3000 steps: max position error {error:.2e} m")
    # 6 starts nudged by 1e-12 m: 5.4388-5.4392e-8 m (3000 steps do not amplify them): 18x below the bound
    assert np.all(np.isfinite(far)) and error < 1e-6


def test_fast_drum_near_centrifuging_keeps_every_grain_inside():
    mat = td.Material()
    radius, length = 0.01, 0.006
    omega = math.sqrt(0.8 * G / radius)                          # Fr = 0.8
    drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=radius, length=length, angular_velocity=omega)
    rad = radii(grains_for_fill(drum, mat.radius, 0.3), mat.radius)
    sim = td.Simulation(mat, td.Effects(), dt=td.dt_fraction(mat, 20))
    k = sim.add_wall(drum)
    sim.add_particles(fill_drum(drum, rad), radius=rad)
    turns = 3
    chunk = 2000
    while sim.drum_angle(k) < 2 * math.pi * turns:
        sim.step(chunk)
        p = sim.snapshot()["position"]
        radial = np.hypot(p[:, 0], p[:, 2])
        assert np.all(radial + rad < radius + 0.02 * rad)
        assert np.all(np.abs(p[:, 1]) + rad < length / 2 + 0.02 * rad)
