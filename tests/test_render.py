"""Both renderers: images not blank, changing as the drum turns, grains where they are."""
import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.fill import fill_drum, grains_for_fill, radii
from taichi_dem.render import DrumCamera, grain_colors, make_renderer
from taichi_dem.render import ggui

KINDS = ["software", pytest.param("ggui", marks=pytest.mark.skipif(
    not ggui.available(), reason="no Vulkan driver here (apt-get install mesa-vulkan-drivers)"))]
DRUM = td.Drum(center=(0.01, -0.02, 0.3), axis=(0, 1, 0), radius=0.025, length=0.01)


def scene(kind, n):
    camera = DrumCamera.along_axis(DRUM, width=320, height=240)
    return camera, make_renderer(kind, camera, n, origin=DRUM.center)


@pytest.mark.parametrize("kind", KINDS)
def test_rendered_drum_is_not_blank_and_changes_as_the_drum_turns(kind):
    r = radii(grains_for_fill(DRUM, 1e-3, 0.3), 1e-3)
    pos = fill_drum(DRUM, r)
    camera, ren = scene(kind, len(r))
    colours = grain_colors("speed", {"radius": r, "velocity": np.zeros_like(pos)})
    a = ren.render(pos, r, colours, drum=DRUM, drum_angle=0.0)
    b = ren.render(pos, r, colours, drum=DRUM, drum_angle=0.7)
    assert a.shape == (240, 320, 3) and a.dtype == np.uint8
    background = np.all(a > 245, axis=2)
    assert 0.15 < 1 - background.mean() < 0.9          # grains and rim cover part of the frame
    assert a.std() > 20
    changed = np.any(a != b, axis=2)
    assert 20 < changed.sum() < 0.05 * changed.size     # only the rotating ticks moved


@pytest.mark.parametrize("kind", KINDS)
def test_a_grain_appears_where_the_camera_projects_it(kind):
    camera, ren = scene(kind, 1)
    centre = np.asarray(DRUM.center) + [0.011, 0.0, -0.007]       # right of and below the axis
    img = ren.render(centre[None, :], np.array([1.5e-3]), np.array([[1.0, 0.0, 0.0]]))
    grain = np.any(img < 235, axis=2)          # not background (no outline drawn here)
    assert np.all(img[grain][:, 0] >= img[grain][:, 1])      # and it is the red grain
    ys, xs = np.nonzero(grain)
    assert len(xs) > 20
    px, py, depth = camera.project(centre[None, :])[0]
    assert px > camera.width / 2 and py > camera.height / 2
    assert xs.mean() + 0.5 == pytest.approx(px, abs=1.5)
    assert ys.mean() + 0.5 == pytest.approx(py, abs=1.5)
    if kind == "software":
        # the splatted disc has the projected radius (GGUI sizes its point sprites by
        # its own rule, ~1.2x larger; only their centres are compared)
        radius_px = np.sqrt(len(xs) / np.pi)
        assert radius_px == pytest.approx(1.5e-3 * camera.pixels_per_metre(depth), rel=0.1)


def test_unknown_renderer_and_coloring_are_refused():
    camera = DrumCamera.along_axis(DRUM)
    with pytest.raises(ValueError, match="renderer must be one of"):
        make_renderer("opengl", camera, 1)
    with pytest.raises(ValueError, match="coloring must be one of"):
        grain_colors("temperature", {"radius": np.ones(1), "velocity": np.zeros((1, 3))})
