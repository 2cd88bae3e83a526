"""Grain-wall contacts against closed forms: resting, sliding into rolling, drums."""
import math

import numpy as np
import pytest

import taichi_dem as td
from helpers import fitted_acceleration

G = 9.81


def one_grain_on_plane(mat, fx, velocity=(0, 0, 0), spin=(0, 0, 0), overlap=None, dt=None):
    m = mat.mass()
    delta = m * G / mat.k_n if overlap is None else overlap
    sim = td.Simulation(mat, fx, dt=dt or td.dt_fraction(mat, 50))
    sim.add_wall(td.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1)))
    sim.add_particles([[0.0, 0.0, mat.radius - delta]], velocity=[velocity], angular_velocity=[spin])
    return sim


@pytest.mark.parametrize("limit_damping", [True, False])
def test_grain_settles_on_plane_at_overlap_mg_over_kn(limit_damping):
    # zeta = 0.5 for the wall contact so that it settles in ~1000 steps
    mat = td.Material(gamma_n=2 * 0.5 * math.sqrt(td.Material().mass() * 1e4))
    fx = td.Effects(gravity=(0, 0, -G), limit_damping=limit_damping)
    sim = one_grain_on_plane(mat, fx, overlap=0.0)
    sim.step(3000)
    snap = sim.snapshot()
    overlap = mat.radius - snap["position"][0, 2]
    assert overlap == pytest.approx(mat.mass() * G / mat.k_n, rel=1e-9)
    assert np.all(np.abs(snap["velocity"]) < 1e-12)


def test_sliding_grain_decelerates_at_mu_g_then_rolls_at_five_sevenths():
    mat = td.Material()
    fx = td.Effects(rolling=None, gravity=(0, 0, -G))
    v0 = 0.1
    sim = one_grain_on_plane(mat, fx, velocity=(v0, 0, 0))
    m, inertia, r = mat.mass(), mat.inertia(), mat.radius
    t_slip = 2 * v0 / (7 * mat.mu * G)
    # sliding phase: v = v0 - mu g t, omega = 5 mu g t / (2 R)
    sim.step(int(0.5 * t_slip / sim.dt))
    s = sim.snapshot()
    assert s["velocity"][0, 0] == pytest.approx(v0 - mat.mu * G * sim.time, rel=1e-3)
    assert s["angular_velocity"][0, 1] == pytest.approx(2.5 * mat.mu * G * sim.time / r, rel=1e-3)
    # friction acts at distance R from the centre, so m R v + I omega_y is kept exactly
    q0 = m * r * v0
    assert m * r * s["velocity"][0, 0] + inertia * s["angular_velocity"][0, 1] == pytest.approx(q0, rel=1e-12)
    # rolling: no slip, v = 5/7 v0 (averaged over the tangential spring's ringing)
    sim.step(int(0.5 * t_slip / sim.dt) + 200)
    vs, ws = [], []
    for _ in range(50):
        sim.step(10)
        s = sim.snapshot()
        vs.append(s["velocity"][0, 0])
        ws.append(s["angular_velocity"][0, 1])
        assert m * r * vs[-1] + inertia * ws[-1] == pytest.approx(q0, rel=1e-12)
    assert np.mean(vs) == pytest.approx(5 / 7 * v0, rel=1e-3)
    assert np.mean(ws) * r == pytest.approx(5 / 7 * v0, rel=1e-3)


def test_rolling_resistance_decelerates_a_rolling_grain_at_five_sevenths_mu_r_g():
    mat = td.Material()
    fx = td.Effects(rolling="sds", gravity=(0, 0, -G))
    v0 = 0.05
    sim = one_grain_on_plane(mat, fx, velocity=(v0, 0, 0), spin=(0, v0 / mat.radius, 0))
    sim.step(2000)                         # rolling spring winds up to its cap
    slope = fitted_acceleration(sim, 40, 100)
    assert slope == pytest.approx(-5 / 7 * mat.mu_r * G, rel=2e-2)


def test_viscous_rolling_torque_is_eta_r_omega_roll_on_a_plane():
    """A grain spinning in place about a horizontal axis, without friction (no sliding torque):
    I dw/dt = -eta_r w. About the plane's normal (a twist) the rolling law gives nothing."""
    mat = td.Material(eta_r=2e-9)
    fx = td.Effects(tangential=False, rolling="viscous", gravity=(0, 0, -G))
    sim = one_grain_on_plane(mat, fx, spin=(0, 100.0, 0))
    n = 5000
    sim.step(n)
    w = sim.snapshot()["angular_velocity"][0, 1]
    # symplectic Euler on w' = -(eta_r / I) w: w_n = w_0 (1 - h eta_r / I)^n
    assert w == pytest.approx(100.0 * (1 - sim.dt * mat.eta_r / mat.inertia()) ** n, rel=1e-9)
    sim = one_grain_on_plane(mat, fx, spin=(0, 0, 100.0))
    sim.step(n)
    assert np.all(sim.snapshot()["angular_velocity"][0] == [0.0, 0.0, 100.0])


@pytest.mark.parametrize("rolling", ["sds", "viscous"])
def test_grain_spinning_about_the_normal_keeps_its_spin_without_twisting(rolling):
    """Rolling resistance acts on the bending part only: a spin about the plane normal meets
    no resistance from it (friction gives none either: the contact point does not slide)."""
    mat = td.Material()
    sim = one_grain_on_plane(mat, td.Effects(rolling=rolling, gravity=(0, 0, -G)), spin=(0, 0, 50.0))
    sim.step(3000)
    assert np.all(sim.snapshot()["angular_velocity"][0] == [0.0, 0.0, 50.0])


def test_twisting_decelerates_a_spinning_grain_at_mu_tw_fn_over_i():
    """Twisting on: once the twisting spring slips, I dw/dt = -mu_tw |F_n| = -mu_tw m g."""
    mat = td.Material()
    sim = one_grain_on_plane(mat, td.Effects(twisting="sds", gravity=(0, 0, -G)), spin=(0, 0, 50.0))
    sim.step(500)                          # the spring winds up to its cap within ~1e-4 s
    w0, t0 = sim.snapshot()["angular_velocity"][0, 2], sim.time
    sim.step(3000)
    w1, t1 = sim.snapshot()["angular_velocity"][0, 2], sim.time
    expected = mat.mu_tw * mat.mass() * G / mat.inertia()
    assert (w0 - w1) / (t1 - t0) == pytest.approx(expected, rel=1e-6)


def drum_with_one_grain(mat, fx, omega, angle, spin):
    drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.025, length=0.01, angular_velocity=omega)
    sim = td.Simulation(mat, fx, dt=td.dt_fraction(mat, 50))
    sim.add_wall(drum)
    rho = drum.radius - mat.radius + mat.mass() * G * math.cos(angle) / mat.k_n
    sim.add_particles([[-rho * math.sin(angle), 0.0, -rho * math.cos(angle)]],
                      angular_velocity=[[0.0, spin, 0.0]])
    return sim, drum


def test_grain_in_rotating_drum_is_carried_along_by_friction():
    mat = td.Material()
    omega = math.pi
    # the drum bottom moves towards -x; friction drags the grain that way and spins it up
    sim, _ = drum_with_one_grain(mat, td.Effects(rolling=None), omega, 0.0, 0.0)
    sim.step(3000)
    s = sim.snapshot()
    assert s["velocity"][0, 0] < 0 and s["position"][0, 0] < 0
    assert s["angular_velocity"][0, 1] > 0
    # without friction nothing carries it
    sim, _ = drum_with_one_grain(mat, td.Effects(tangential=False, rolling=None), omega, 0.0, 0.0)
    sim.step(3000)
    s = sim.snapshot()
    assert abs(s["position"][0, 0]) < 1e-15 and np.all(s["angular_velocity"] == 0)


def test_rolling_resistance_holds_grain_in_drum_at_atan_mu_r():
    """Steady rolling in a drum: friction R F_t balances the rolling torque mu_r N R
    (R* = R at a wall), so the grain sits at tan(theta) = mu_r up the rising side,
    spinning so that its contact point moves with the wall: omega = Omega R_d / R."""
    mat = td.Material()
    omega = math.pi
    theta = math.atan(mat.mu_r)
    sim, drum = drum_with_one_grain(mat, td.Effects(rolling="sds"), omega, theta,
                                    omega * 0.025 / mat.radius)
    angles, spins = [], []
    for _ in range(100):
        sim.step(100)
        p = sim.snapshot()
        angles.append(math.atan2(-p["position"][0, 0], -p["position"][0, 2]))
        spins.append(p["angular_velocity"][0, 1])
    assert np.mean(angles[20:]) == pytest.approx(theta, rel=0.05)
    assert np.max(np.abs(np.array(angles[20:]) - theta)) < 0.2 * theta
    assert np.mean(spins[20:]) == pytest.approx(omega * drum.radius / mat.radius, rel=1e-2)


def tilting_table(mat, omega=0.0, sim_kw=None):
    """A grain resting at overlap m g / k_n on the plane z = 0, which can tilt about the y
    axis through the contact point's foot (its right-handed turn lowers +x)."""
    sim = td.Simulation(mat, td.Effects(rolling="sds"), dt=td.dt_fraction(mat, 20), **(sim_kw or {}))
    k = sim.add_wall(td.PlaneWall((0, 0, 0), (0, 0, 1), axis=(0, 1, 0), angular_velocity=omega))
    sim.add_particles([[0.0, 0.0, mat.radius - mat.mass() * 9.81 / mat.k_n]])
    return sim, k


def slope_frame(theta):
    """Down-slope tangent and normal of the plane z = 0 turned by theta about +y."""
    return np.array([math.cos(theta), 0, -math.sin(theta)]), np.array([math.sin(theta), 0, math.cos(theta)])


def test_a_tilting_table_holds_a_grain_to_atan_mu_r_and_then_it_rolls_as_the_closed_form():
    """The plane tilts at Omega = 0.5 rad/s. Held (once the start's transient, ~50 ms, has
    died away), the grain's rolling spring winds up as the
    moment m g R sin(theta) it must carry grows: it creeps down the slope at
    m g R^2 Omega cos(theta) / k_r (5.1e-5 m/s). At tan(theta*) = mu_r the moment reaches
    mu_r R N and the grain rolls, its speed along the turning plane growing as
    5/7 g (sin(theta) - mu_r cos(theta)), so at theta:
    v = 5/7 g / Omega (cos(theta*) - cos(theta) - mu_r (sin(theta) - sin(theta*))) + creep.
    (The turning frame's own terms are below 1e-3 of these.) A plane whose normal did not turn,
    or whose velocity were left out, would give no rolling at all or drag the grain along."""
    mat = td.Material()
    omega, g, R = 0.5, 9.81, mat.radius
    sim, k = tilting_table(mat)
    sim.step(20000)                                        # at rest on the level table
    sim.set_drum_speed(k, omega)
    theta_star = math.atan(mat.mu_r)
    creep = mat.mass() * g * R**2 * omega * math.cos(theta_star) / mat.k_r
    rows = []
    for _ in range(40):
        sim.step(1000)
        s = sim.snapshot()
        theta = sim.drum_angle(k)
        t, n = slope_frame(theta)
        v_rel = s["velocity"][0] @ t - omega * (s["position"][0] @ n)   # speed along the turning plane
        rows.append((theta, v_rel))
    held = [v for th, v in rows if 0.5 * theta_star < th < 0.9 * theta_star]   # after the start's transient
    assert len(held) >= 8 and np.allclose(held, creep, rtol=0.03), (held, creep)
    assert rows[-1][0] == pytest.approx(40000 * omega * sim.dt, rel=1e-12)

    def closed(theta):
        return 5 / 7 * g / omega * (math.cos(theta_star) - math.cos(theta)
                                    - mat.mu_r * (math.sin(theta) - math.sin(theta_star))) + creep
    # rolling: near theta* the speed grows as (theta - theta*)^2, so an onset 0.1 deg off would
    # be 15 % off at the end
    rolling = [(th, v) for th, v in rows if th > theta_star + math.radians(0.4)]
    assert len(rolling) >= 8
    for th, v in rolling:
        assert v == pytest.approx(closed(th), rel=0.02), math.degrees(th)
    assert rows[-1][1] == pytest.approx(closed(rows[-1][0]), rel=0.01)


def test_a_plane_turned_and_stopped_bounces_a_grain_as_the_static_plane_at_that_angle():
    """Turned by 0.3 rad about an axis off the plane, then stopped: a grain dropped on it
    bounces as on a PlaneWall built at the turned point and normal (same restitution and
    contact time, to round-off: the turn's cos and sin are this code's own series)."""
    mat = td.Material()
    axis = np.array([0.0, 1.0, 0.0])
    centre = np.array([0.0, 0.0, -0.01])
    angle = 0.3
    c, s_ = math.cos(angle), math.sin(angle)
    turn = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])        # about +y
    n_turned = turn @ np.array([0.0, 0.0, 1.0])
    p_turned = centre + turn @ (np.zeros(3) - centre)
    start = p_turned + n_turned * (mat.radius + 1e-5)
    v0 = -0.1 * n_turned
    runs = []
    for wall in ("turned", "static"):
        sim = td.Simulation(mat, td.Effects(rolling="sds", gravity=None), dt=td.dt_fraction(mat, 50))
        if wall == "turned":
            k = sim.add_wall(td.PlaneWall((0, 0, 0), (0, 0, 1), axis=tuple(axis), center=tuple(centre),
                                          angular_velocity=angle / (1000 * sim.dt)))
            sim.add_particles([start + 0.02 * n_turned], velocity=[[0, 0, 0]])
            sim.step(1000)                                  # the grain far above, not moving
            sim.set_drum_speed(k, 0.0)
            assert sim.drum_angle(k) == pytest.approx(angle, rel=1e-12)
            sim = _moved(sim, start, v0)
        else:
            sim.add_wall(td.PlaneWall(tuple(p_turned), tuple(n_turned)))
            sim.add_particles([start], velocity=[v0])
        sim.step(3000)
        runs.append(sim.snapshot())
    np.testing.assert_allclose(runs[0]["velocity"], runs[1]["velocity"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(runs[0]["angular_velocity"], runs[1]["angular_velocity"], rtol=0, atol=1e-9)
    assert runs[1]["velocity"][0] @ n_turned > 0.09                       # it did bounce


def _moved(sim, position, velocity):
    """The simulation with its one grain put at ``position`` moving at ``velocity`` (through
    its state dict, as a checkpoint would carry it; positions there are relative to the
    simulation's origin)."""
    state = sim.state_dict()
    arrays = state["arrays"]
    origin = np.asarray(state["config"]["origin"], float)
    arrays["state_position"] = np.array([position - origin], dtype=arrays["state_position"].dtype)
    arrays["state_velocity"] = np.array([velocity], dtype=arrays["state_velocity"].dtype)
    return td.Simulation.from_state_dict(state)


def test_a_tilting_table_resumes_bit_for_bit_and_static_planes_cannot_be_turned(tmp_path):
    mat = td.Material()
    a, k = tilting_table(mat, omega=0.8)
    a.step(3000)
    a.save(str(tmp_path / "tilt.npz"))
    a.step(3000)
    b = td.Simulation.load(str(tmp_path / "tilt.npz"))
    b.step(3000)
    for key in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(a.snapshot()[key], b.snapshot()[key])
    assert b.drum_angle(k) == pytest.approx(0.8 * 6000 * a.dt, rel=1e-12)
    with pytest.raises(ValueError, match="need an axis to turn about"):
        td.PlaneWall(angular_velocity=1.0)
    sim = td.Simulation()
    k = sim.add_wall(td.PlaneWall())
    with pytest.raises(ValueError, match="PlaneWall with an axis"):
        sim.set_drum_speed(k, 1.0)
