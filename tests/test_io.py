"""Output files: atomic writes, NPZ and VTK snapshots."""
import os

import numpy as np
import pytest

from taichi_dem.io.atomic import atomic_path, write_png, write_text
from taichi_dem.io.snapshots import load_npz, save_npz, save_vtk


def test_atomic_write_replaces_whole_file_or_nothing(tmp_path):
    target = tmp_path / "table.csv"
    write_text(str(target), "a,b\n1,2\n")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(str(target)) as tmp:
            with open(tmp, "w") as f:
                f.write("half a li")
            raise KeyboardInterrupt          # interrupted mid-write
    assert target.read_text() == "a,b\n1,2\n"
    assert os.listdir(tmp_path) == ["table.csv"]


def test_png_npz_and_vtk_round_trip(tmp_path):
    import imageio.v3 as iio
    img = (np.arange(24 * 32 * 3) % 251).astype(np.uint8).reshape(24, 32, 3)
    write_png(str(tmp_path / "f.png"), img)
    np.testing.assert_array_equal(iio.imread(tmp_path / "f.png"), img)
    rng = np.random.default_rng(0)
    snap = {k: rng.normal(size=(5, 3)) for k in ("position", "velocity", "angular_velocity", "angle")}
    snap["radius"] = np.full(5, 1e-3)
    save_npz(str(tmp_path / "s.npz"), snap, time=0.25)
    back = load_npz(str(tmp_path / "s.npz"))
    np.testing.assert_array_equal(back["velocity"], snap["velocity"])
    assert float(back["time"]) == 0.25
    path = save_vtk(str(tmp_path / "s.vtu"), snap)
    head = open(path, "rb").read(2000).decode("latin-1")
    assert 'type="UnstructuredGrid"' in head and 'NumberOfPoints="5"' in head
    for name in ("radius", "velocity", "angular_velocity", "speed"):
        assert f'Name="{name}"' in head
    with pytest.raises(ValueError, match="must end in .vtu"):
        save_vtk(str(tmp_path / "s.vtk"), snap)
