"""Both renderers: images not blank, changing as the drum turns, grains where they are."""
import os

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem.scenes.fill import fill_drum, grains_for_fill, radii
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


# ---- the overlay: time, drum speed and colour key on each frame ----------------------------
from taichi_dem.render import overlay  # noqa: E402
from taichi_dem.render.colors import ramp  # noqa: E402

PANELS = {"speed": {"info", "colourbar"}, "radius": {"info", "colourbar"}, "initial": {"info", "legend"},
          "uniform": {"info"}}


def noise(h, w, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)


def annotate(img, coloring, **kw):
    args = dict(time_s=0.35, drum_rpm=30.0, coloring=coloring, speed_scale=0.2, radius_range=(0.8e-3, 1.2e-3))
    args.update(kw)
    lines = overlay.info_lines(args["time_s"], args["drum_rpm"])
    layout = overlay.plan(img.shape[1], img.shape[0], lines, coloring, args["speed_scale"], args["radius_range"])
    return overlay.annotate(img, **args), layout


def inside_any(shape, boxes):
    mask = np.zeros(shape[:2], bool)
    for x0, y0, x1, y1 in boxes:
        mask[y0:y1, x0:x1] = True
    return mask


@pytest.mark.parametrize("size", [(800, 600), (600, 800), (160, 120)])
@pytest.mark.parametrize("coloring", sorted(PANELS))
def test_overlay_changes_the_frame_only_inside_its_panels(coloring, size):
    w, h = size
    raw = noise(h, w)
    out, layout = annotate(raw, coloring)
    assert out.shape == raw.shape and out.dtype == np.uint8
    assert {p.name for p in layout.panels} == PANELS[coloring]
    changed = np.any(out != raw, axis=2)
    boxes = [p.box for p in layout.panels]
    assert not np.any(changed & ~inside_any(raw.shape, boxes))
    for x0, y0, x1, y1 in boxes:                 # every panel drew its ground and its text
        assert changed[y0:y1, x0:x1].mean() > 0.8
        assert np.any(np.all(out[y0:y1, x0:x1] < 60, axis=2))       # dark text
    # the input is not modified in place
    np.testing.assert_array_equal(raw, noise(h, w))


@pytest.mark.parametrize("size", [(800, 600), (600, 800)])
def test_colour_bar_reproduces_the_ramp_at_its_ticks(size):
    w, h = size
    out, layout = annotate(np.full((h, w, 3), 255, np.uint8), "speed")
    bar = layout.panel("colourbar").bar
    assert list(bar.ticks) == pytest.approx([0.0, 0.1, 0.2]) and bar.labels == ["0.0", "0.1", "0.2"]
    x0, y0, x1, y1 = bar.box
    # find the tick marks in the image (dark pixels just outside the bar), not from the layout
    if bar.vertical:
        beside = np.all(out[y0:y1, x1 + 1] < 60, axis=1)
        along = np.nonzero(beside)[0] + y0
        strip = out[along, (x0 + x1) // 2]
    else:
        beside = np.all(out[y1 + 1, x0:x1] < 60, axis=1)
        along = np.nonzero(beside)[0] + x0
        strip = out[(y0 + y1) // 2, along]
    assert len(along) == 3                      # one pixel wide each
    values = np.array([0.0, 0.1, 0.2])
    order = np.argsort(bar.pixel(values))       # a vertical bar has 0 at the bottom
    assert along.tolist() == bar.pixel(values)[order].tolist()
    # the bar's colour at the tick for 0 / 0.1 / 0.2 m/s is the ramp at 0 / 0.5 / 1
    np.testing.assert_allclose(strip.astype(float), ramp(values[order] / 0.2) * 255, atol=2.0)
    # and between the ticks it follows the ramp too: sample a quarter of the way up
    q = bar.pixel(0.05)
    sample = out[q, (x0 + x1) // 2] if bar.vertical else out[(y0 + y1) // 2, q]
    np.testing.assert_allclose(sample.astype(float), ramp([0.25])[0] * 255, atol=3.0)


def test_radius_bar_spans_the_grain_radii_and_a_single_size_gets_a_swatch():
    out, layout = annotate(np.full((600, 800, 3), 255, np.uint8), "radius", radius_range=(0.8e-3, 1.2e-3))
    bar = layout.panel("colourbar").bar
    assert bar.labels == ["0.80", "1.20"] and (bar.lo, bar.hi) == pytest.approx((0.8, 1.2))
    x0, y0, x1, y1 = bar.box
    cx = (x0 + x1) // 2
    np.testing.assert_allclose(out[[y1 - 1, y0], cx].astype(float), ramp([0.0, 1.0]) * 255, atol=1.0)
    out, layout = annotate(np.full((600, 800, 3), 255, np.uint8), "radius", radius_range=(1e-3, 1e-3))
    legend = layout.panel("legend")
    assert layout.panel("colourbar") is None and "1.00 mm" in legend.texts[0][2]


def test_legend_swatches_are_the_grain_colours():
    out, layout = annotate(np.full((600, 800, 3), 255, np.uint8), "initial")
    snap = {"radius": np.ones(2), "velocity": np.zeros((2, 3))}
    grains = grain_colors("initial", snap, initial_h=np.array([-1.0, 1.0]))
    legend = layout.panel("legend")
    assert [t[2] for t in legend.texts] == ["started left", "started right"]
    for ((sx0, sy0, sx1, sy1), _), rgb in zip(legend.swatches, grains):
        np.testing.assert_array_equal(out[(sy0 + sy1) // 2, (sx0 + sx1) // 2], np.rint(rgb * 255))


def test_time_and_rpm_text():
    assert overlay.rpm(np.pi) == pytest.approx(30.0)
    assert overlay.info_lines(0.35, overlay.rpm(2 * np.pi)) == ["t = 0.350 s", "drum 60.0 rpm"]
    np.testing.assert_allclose(overlay.nice_ticks(0.2), [0.0, 0.1, 0.2])
    np.testing.assert_allclose(overlay.nice_ticks(0.3), [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(overlay.nice_ticks(1.0), [0.0, 0.5, 1.0])
    # the text is drawn: another time changes the info panel
    a, layout = annotate(np.full((600, 800, 3), 255, np.uint8), "uniform", time_s=0.35)
    b, _ = annotate(np.full((600, 800, 3), 255, np.uint8), "uniform", time_s=0.45)
    x0, y0, x1, y1 = layout.panel("info").box
    assert np.any(a[y0:y1, x0:x1] != b[y0:y1, x0:x1])


@pytest.mark.parametrize("size", [(16, 16), (20, 12), (1, 1)])
def test_a_tiny_frame_is_left_alone_rather_than_crashing(size):
    w, h = size
    raw = noise(h, w)
    for coloring in PANELS:
        out, layout = annotate(raw, coloring)
        assert layout.panels == []
        np.testing.assert_array_equal(out, raw)


@pytest.mark.parametrize("kind", KINDS)
def test_overlay_panels_cover_nothing_the_renderer_drew(kind):
    """At the default 800 x 600 the drum (rim and grains) is centred: the panels sit beside it."""
    r = radii(grains_for_fill(DRUM, 1e-3, 0.5), 1e-3)
    pos = fill_drum(DRUM, r)
    camera = DrumCamera.along_axis(DRUM, width=800, height=600)
    ren = make_renderer(kind, camera, len(r), origin=DRUM.center)
    snap = {"radius": r, "velocity": np.zeros_like(pos)}
    for coloring in PANELS:
        raw = ren.render(pos, r, grain_colors(coloring, snap, initial_h=pos[:, 0]), drum=DRUM, drum_angle=0.3)
        out, layout = annotate(raw, coloring)
        drawn = np.any(raw < 245, axis=2)
        assert drawn.mean() > 0.1
        assert not np.any(drawn & inside_any(raw.shape, [p.box for p in layout.panels]))
        assert np.any(out != raw)


class FixedRenderer:
    """Stands in for a renderer: always the same (noise) image."""
    name = "fixed"

    def __init__(self, h=120, w=160):
        self.image = noise(h, w, seed=3)

    def render(self, position, radius, colors, drum=None, drum_angle=0.0):
        return self.image.copy()


@pytest.mark.parametrize("coloring", ["speed", "initial"])
def test_recorder_annotates_its_frames_unless_told_not_to(tmp_path, coloring):
    import imageio.v3 as iio
    from taichi_dem.run.drum_recorder import DrumRecorder

    drum = td.Drum(center=(0.0, 0.0, 0.0), axis=(0, 1, 0), radius=0.025, length=0.01)
    r = radii(grains_for_fill(drum, 1e-3, 0.2), 1e-3, 0.2, seed=1)
    pos = fill_drum(drum, r)
    sim = td.Simulation()             # never stepped: its snapshot is the initial state, t = 0
    k = sim.add_wall(drum)
    sim.add_particles(pos, radius=r)
    sim.set_drum_speed(k, np.pi)      # 30 rpm
    ren = FixedRenderer()
    frames = {}
    for annotate_ in (False, True):
        rec = DrumRecorder(str(tmp_path / str(annotate_)), sim, k, ren, coloring, initial_h=pos[:, 0],
                           npz=False, vtk=False, annotate=annotate_)
        rec.frame()
        frames[annotate_] = iio.imread(rec.frames[0])
        assert rec.render_seconds > 0
    np.testing.assert_array_equal(frames[False], ren.image)            # untouched
    expected = overlay.annotate(ren.image, time_s=0.0, drum_rpm=30.0, coloring=coloring, speed_scale=0.2,
                                radius_range=(r.min(), r.max()))
    np.testing.assert_array_equal(frames[True], expected)              # time, rpm and key as given
    assert np.any(frames[True] != ren.image)


@pytest.mark.parametrize("lo, hi, limited_by", [((-0.01, -0.002, -0.005), (0.01, 0.002, 0.015), "up"),
                                                ((-0.04, -0.002, 0.0), (0.04, 0.002, 0.01), "right")])
def test_a_camera_frames_any_box_with_its_margin(lo, hi, limited_by):
    """Camera.framing (no drum needed): the box's near face spans exactly 1/margin of the image
    along the limiting direction and less along the other; every corner is in the image."""
    from taichi_dem.render import Camera
    cam = Camera.framing(lo, hi, view=(0, 1, 0), gravity=(0, 0, -9.81), width=400, height=300, margin=1.25)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    px = cam.project(corners)
    assert np.all((px[:, 0] >= 0) & (px[:, 0] <= 400) & (px[:, 1] >= 0) & (px[:, 1] <= 300))
    near = px[np.isclose(px[:, 2], px[:, 2].min())]
    rows, cols = np.ptp(near[:, 1]), np.ptp(near[:, 0])
    if limited_by == "up":
        assert rows == pytest.approx(300 / 1.25, rel=1e-9) and cols < 400 / 1.25
    else:
        assert cols == pytest.approx(400 / 1.25, rel=1e-9) and rows < 300 / 1.25
    assert np.allclose(cam.target, (np.array(lo) + np.array(hi)) / 2)
    with pytest.raises(ValueError, match="hi >= lo"):
        Camera.framing(hi, lo)


_NO_INI_SCRIPT = """
import gc, json, sys
import numpy as np
import taichi_dem as td
from taichi_dem.render import DrumCamera, ggui, make_renderer
td.init()
assert ggui.available()                         # the probe, run from here
drum = td.Drum(center=(0, 0, 0), axis=(0, 1, 0), radius=0.025, length=0.01)
camera = DrumCamera.along_axis(drum, width=64, height=48)
folders = []
for end in ("close", "collect", "exit"):
    ren = make_renderer("ggui", camera, 1)
    img = ren.render(np.zeros((1, 3)), np.array([2e-3]), np.array([[1.0, 0.0, 0.0]]), drum=drum)
    assert img.std() > 0
    folders.append(ren._folder)
    if end == "close":
        ren.close()
    elif end == "collect":
        del ren
        gc.collect()
json.dump(folders, sys.stdout)                  # the last renderer is alive at exit
"""


@pytest.mark.skipif(not ggui.available(), reason="no Vulkan driver here (apt-get install mesa-vulkan-drivers)")
def test_ggui_leaves_no_imgui_ini_where_it_runs(tmp_path):
    """Dear ImGui in GGUI writes imgui.ini into the current directory when a window is
    destroyed: GGUI's probe and a renderer closed, collected, or alive at the interpreter's
    exit leave nothing in the directory a process renders from (a fresh process, so that
    its probe runs there and its exit is seen), and their private folders are removed."""
    import json
    import subprocess
    import sys
    run = subprocess.run([sys.executable, "-c", _NO_INI_SCRIPT], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    folders = json.loads(run.stdout.strip().splitlines()[-1])
    assert len(folders) == 3 and not any(os.path.exists(f) for f in folders)
