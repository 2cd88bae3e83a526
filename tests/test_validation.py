"""Bad input is refused with a message naming the parameter and what is allowed."""
import numpy as np
import pytest

import taichi_dem as td

TABLE1 = td.Material()


@pytest.mark.parametrize("name", ["density", "radius", "k_n"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_material_refuses_non_positive_required_coefficients(name, value):
    with pytest.raises(ValueError, match=f"{name} must be > 0"):
        td.Material(**{name: value})


@pytest.mark.parametrize("name", ["gamma_n", "k_t", "gamma_t", "mu", "eta_r", "k_r", "gamma_r", "mu_r"])
def test_material_refuses_negative_coefficients_but_allows_zero(name):
    with pytest.raises(ValueError, match=f"{name} must be >= 0"):
        td.Material(**{name: -1e-9})
    assert getattr(td.Material(**{name: 0.0}), name) == 0.0


def test_material_refuses_non_numbers():
    with pytest.raises(TypeError, match="k_n must be a real number"):
        td.Material(k_n="stiff")
    with pytest.raises(ValueError, match="mu must be finite"):
        td.Material(mu=float("inf"))


def tangential_bound(mat, radius):
    """Stability bound [s] of the stiffest mode of two equal grains, written out here.

    The tangential spring couples translation and rotation: omega_t^2 = k_t (1/m_i + 1/m_j
    + R_i^2/I_i + R_j^2/I_j) = 7 k_t / m (I = 2/5 m R^2), with damping rate c = 7 gamma_t / m.
    Symplectic Euler on x'' + c x' + w^2 x = 0 has the step matrix [[1 - h^2 w^2, h (1 - h c)],
    [-h w^2, 1 - h c]]: trace 2 - h c - h^2 w^2, determinant 1 - h c; the Jury conditions give
    h^2 w^2 + 2 h c < 4, i.e. h < (sqrt(c^2 + 4 w^2) - c) / w^2 (2 / w undamped). The normal
    mode (w^2 = 2 k_n / m) is softer."""
    m = 4 / 3 * np.pi * mat.density * radius**3
    w2, c = 7 * mat.k_t / m, 7 * mat.gamma_t / m
    normal = 2 / np.sqrt(2 * mat.k_n / m)
    bound = (np.sqrt(c * c + 4 * w2) - c) / w2
    assert bound < normal and bound < 2 / np.sqrt(w2)
    return bound


def test_dt_must_be_positive_and_below_the_stability_bound():
    mat = td.Material()
    with pytest.raises(ValueError, match="dt must be > 0"):
        td.Simulation(mat, dt=0.0)
    with pytest.raises(ValueError, match="dt must be > 0"):
        td.Simulation(mat, dt=-1e-6)
    bound = tangential_bound(TABLE1, TABLE1.radius)               # 3.14e-5 s = t_c / 2.3
    assert td.critical_dt(mat, td.Effects()) == pytest.approx(bound, rel=1e-12)
    with pytest.raises(ValueError, match=r"past the stability bound .* tangential mode"):
        td.Simulation(mat, dt=1.001 * bound)
    td.Simulation(mat, dt=0.999 * bound)


def test_dt_is_checked_against_the_smallest_grain():
    """The bound scales as R^(3/2): a 0.5 mm grain among 1 mm ones sets it."""
    mat = td.Material()
    small = tangential_bound(TABLE1, 0.5e-3)
    assert small == pytest.approx(tangential_bound(TABLE1, 1e-3) * 0.5**1.5, rel=1e-2)
    for dt, refused in [(1.001 * small, True), (0.999 * small, False)]:
        sim = td.Simulation(mat, dt=dt)
        sim.add_particles([[0, 0, 0], [0.01, 0, 0]], radius=[1e-3, 0.5e-3])
        if refused:
            with pytest.raises(ValueError, match="radius 0.0005"):
                sim.step(1)
        else:
            sim.step(1)


def test_precision_and_periodic_are_checked():
    with pytest.raises(ValueError, match=r"precision must be one of \('f32', 'f64'\)"):
        td.Simulation(precision="f16")
    with pytest.raises(ValueError, match="periodic axis must be one of"):
        td.Simulation(periodic={"w": (0, 1)})
    with pytest.raises(ValueError, match="needs hi > lo"):
        td.Simulation(periodic={"x": (1.0, 0.0)})


@pytest.mark.parametrize("kwargs, error, match", [
    ({"position": np.zeros((3, 2))}, ValueError, r"position must have shape \(N, 3\)"),
    ({"position": [[0, 0, float("nan")]]}, ValueError, "position must be finite; row 0"),
    ({"position": [["a", "b", "c"]]}, TypeError, "position must be an"),
    ({"position": np.zeros((2, 3)), "velocity": np.zeros((3, 3))}, ValueError, r"velocity must have shape \(2, 3\)"),
    ({"position": np.zeros((1, 3)), "velocity": [[0, np.inf, 0]]}, ValueError, "velocity must be finite"),
    ({"position": np.zeros((2, 3)), "radius": -1e-3}, ValueError, "radius must be finite and > 0"),
    ({"position": np.zeros((2, 3)), "radius": [1e-3]}, ValueError, r"radius must be a scalar or have shape \(2,\)"),
])
def test_add_particles_refuses_bad_arrays(kwargs, error, match):
    sim = td.Simulation()
    with pytest.raises(error, match=match):
        sim.add_particles(**kwargs)


def test_walls_and_steps_are_checked():
    sim = td.Simulation()
    with pytest.raises(TypeError, match="wall must be a PlaneWall, Drum or MeshWall"):
        sim.add_wall("floor")
    with pytest.raises(ValueError, match="normal must be a non-zero vector"):
        td.PlaneWall(normal=(0, 0, 0))
    with pytest.raises(ValueError, match="radius must be > 0"):
        td.Drum(radius=-0.01)
    with pytest.raises(ValueError, match="n must be >= 0"):
        sim.step(-1)
    with pytest.raises(TypeError, match="n must be an integer"):
        sim.step(1.5)
    with pytest.raises(ValueError, match="no grains"):
        sim.step(1)


def test_grains_outside_the_walls_at_start_are_refused():
    drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.01, length=0.006)
    sim = td.Simulation()
    sim.add_wall(drum)
    sim.add_particles([[0, 0, 0], [0.0095, 0, 0]])            # the second pokes through the shell
    with pytest.raises(ValueError, match=r"grain 1 .* starts outside wall 0 \(Drum\)"):
        sim.step(1)
    sim = td.Simulation()
    sim.add_wall(drum)
    sim.add_particles([[0, 0.0028, 0]])                        # through an end wall
    with pytest.raises(ValueError, match="starts outside wall 0"):
        sim.step(1)
    sim = td.Simulation()
    sim.add_wall(td.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1)))
    sim.add_particles([[0, 0, 0.002], [0, 0.01, -0.001]])
    with pytest.raises(ValueError, match=r"grain 1 .* starts behind wall 0 \(PlaneWall\)"):
        sim.step(1)


def test_overlapping_grains_at_start_are_warned_about():
    sim = td.Simulation(td.Material(), td.Effects(gravity=None))
    sim.add_particles([[0, 0, 0], [1.9e-3, 0, 0], [0.01, 0, 0]])
    with pytest.warns(UserWarning, match=r"1 pairs of grains start overlapping .* grains 0 and 1, 10\.0%"):
        sim.step(1)


def test_a_run_that_goes_non_finite_stops_at_once_naming_step_grain_and_quantity(tmp_path):
    from taichi_dem.run.drum_recorder import DrumRecorder
    from taichi_dem.render import DrumCamera, make_renderer

    drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.01, length=0.006)
    sim = td.Simulation(td.Material(), td.Effects())
    k = sim.add_wall(drum)
    sim.add_particles([[0, 0, -0.008], [0.003, 0, -0.008], [-0.003, 0, -0.008]])
    sim.step(5)
    slot = int(np.flatnonzero(sim._ids == 2)[0])              # grain 2's place in the fields
    sim.state.velocity[slot] = [float("nan"), 0.0, 0.0]       # a corrupted state
    with pytest.raises(td.NonFiniteStateError, match=r"at step 6 .* grain 2 has non-finite position, velocity"):
        sim.step(10)
    assert sim.steps == 6
    rec = DrumRecorder(str(tmp_path), sim, k, make_renderer("software", DrumCamera.along_axis(drum, width=64,
                                                                                                height=48), 3))
    with pytest.raises(FloatingPointError, match="frame 0 not written"):
        rec.frame()
    assert not (tmp_path / "frames" / "frame_00000.png").exists()


def test_mesh_walls_refuse_bad_meshes_and_grains_cutting_into_them():
    import numpy as np
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    for kwargs, exc, name in [
            (dict(vertices=square[:, :2], faces=faces), ValueError, "vertices"),
            (dict(vertices=square, faces=faces + 2), ValueError, "faces"),
            (dict(vertices=square, faces=np.array([[0, 1, 1]])), ValueError, "degenerate"),
            (dict(vertices=square, faces=faces + 0.5), TypeError, "faces"),
            (dict(vertices=square * np.nan, faces=faces), ValueError, "vertices"),
            (dict(vertices=square, faces=faces, axis=(0, 0, 0)), ValueError, "axis"),
            (dict(vertices=square, faces=faces, angular_velocity=float("inf")), ValueError, "angular_velocity"),
            (dict(vertices=square, faces=faces, material="steel"), TypeError, "material")]:
        with pytest.raises(exc, match=name):
            td.MeshWall(**kwargs)
    sim = td.Simulation()
    sim.add_wall(td.MeshWall(square * 0.01, faces))
    sim.add_particles([[0.005, 0.005, 0.0009], [0.005, 0.002, 0.002]])   # the first cuts in by 0.1 mm
    with pytest.raises(ValueError, match="grain 0 .* starts cutting into wall 0 \\(MeshWall\\); 1 grains"):
        sim.step(1)
    with pytest.raises(FileNotFoundError, match="no_such.stl"):
        td.MeshWall.from_file("no_such.stl")
    with pytest.raises(ValueError, match="periodic"):
        td.Simulation(periodic={"x": (0.0, 0.01)}).add_wall(td.MeshWall(square * 0.01, faces))
    # a soup (each face its own corners) is merged into one surface: the edge is shared
    soup = td.MeshWall(square[[0, 1, 2, 0, 2, 3]], np.arange(6).reshape(2, 3))
    assert len(soup.vertices) == 4 and soup.faces.max() == 3


def test_a_grain_inside_a_closed_mesh_solid_is_refused():
    """A grain in the middle of a lifter bar (far from its faces) starts inside the solid."""
    from taichi_dem.walls.mesh_shapes import drum_with_lifters
    wall = td.MeshWall(*drum_with_lifters(0.025, 0.01, 32, 4, lifter_height=0.008, lifter_width=0.006,
                                          axis=(0, 1, 0)), axis=(0, 1, 0))
    sim = td.Simulation()
    sim.add_wall(wall)
    sim.add_particles([[0.021, 0.0, 0.0], [0.0, 0.0, -0.01]], radius=0.001)   # in bar 0; in the drum
    with pytest.raises(ValueError, match="grain 0 .* inside the solid of wall 0 \\(MeshWall\\); 1 grains"):
        sim.step(1)
