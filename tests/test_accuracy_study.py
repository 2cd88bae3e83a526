"""The accuracy-cost study on the sweep: the quick study end to end, its cost runs the same
physics as the single pairs, the steps timed growing with k, a rerun that runs nothing.
No test here asserts a speed."""
import argparse
import csv
import math

import pytest

from taichi_dem import Material
from taichi_dem.model import timestep
from taichi_dem.bench import accuracy_cost as study
from taichi_dem.sweep import load
from taichi_dem.sweep.results import read

pytest.importorskip("dask.distributed")


# the quick study runs for 45-60 s (its points each in a process of their own): in the slow set
QUICK_STUDY = pytest.mark.slow


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    args = argparse.Namespace(out=str(out), quick=True, workers=2, no_drum=False, quiet=True)
    study.run(args)
    return out, args, {(r["case"], r["dt_fraction"], r["precision"], r["skin"]): r
                       for r in read(str(out / "results.csv"))}


@QUICK_STUDY
def test_quick_study_writes_csv_md_png_with_rows_for_each_case(quick):
    out, _, results = quick
    assert all(r["status"] == "done" for r in results.values()), results
    with open(out / "accuracy_cost.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["case"] for r in rows} == {"head-on", "wall", "packing", "drum"}
    assert len(rows) == len(results) == len(study.settings(quick=True))
    assert all(float(r["wall_per_sim_s"]) > 0 and float(r["steps_timed"]) > 0 for r in rows)
    md = (out / "accuracy_cost.md").read_text()
    assert "| head-on | t_c/50 | f64 |" in md and "reference" in md
    assert ("bounded: |diff| <" in md) or ("resolved:" in md)
    assert (out / "accuracy_cost.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@QUICK_STUDY
def test_cost_runs_are_the_physics_of_the_single_pair(quick):
    _, _, results = quick
    e0 = timestep.restitution(Material())
    for k, tol in ((10.0, 3e-4), (50.0, 1e-5)):
        r = results["head_on", k, "f64", 0.2]
        assert r["cost_run_restitution"] == pytest.approx(e0, rel=tol)       # 1000 pairs against the closed form
        assert r["cost_run_restitution"] == pytest.approx(r["restitution"], rel=1e-12)
        assert r["cost_run_deviation"] < 1e-12 and r["grains"] == 2000     # every pair as the single one
        w = results["wall", k, "f64", 0.2]
        assert w["cost_run_deviation"] < 1e-9 and w["grains"] == 1000


@QUICK_STUDY
def test_the_steps_timed_grow_with_k(quick):
    _, _, results = quick
    for case in ("head_on", "wall"):
        coarse, fine = (results[case, k, "f64", 0.2]["steps_timed"] for k in (10.0, 50.0))
        assert 3.0 < fine / coarse < 5.5, (case, coarse, fine)       # ~ proportional to k, not ~1


@QUICK_STUDY
def test_drum_settings_share_one_settled_start_and_report_an_error_bar(quick):
    _, _, results = quick
    drums = [r for (case, *_), r in results.items() if case == "drum"]
    assert len(drums) == 2 and len({r["start_checksum"] for r in drums}) == 1
    assert all(math.isfinite(r["angle_deg"]) and r["angle_se_deg"] > 0 for r in drums)


@QUICK_STUDY
def test_a_rerun_runs_nothing(quick, capsys):
    out, args, _ = quick
    capsys.readouterr()
    study.run(args)
    n = len(study.settings(quick=True))
    assert f"{n} points: {n} done before, 0 to run" in capsys.readouterr().out


def test_the_full_study_is_a_valid_spec_of_distinct_points():
    points = load(study.spec()).points()
    assert len({p.id for p in points}) == len(points) == len(study.settings())
    assert points[0].params["case"] == "drum" and points[0].params["dt_fraction"] == study.DRUM_REFERENCE_K
    assert {p.params["case"] for p in load(study.spec(drum=False)).points()} == {"head_on", "wall", "packing"}


def test_drum_differences_are_resolved_or_bounded():
    assert study.verdict(1.5, 0.5).startswith("resolved: +1.50")
    assert study.verdict(-0.4, 0.5) == "bounded: |diff| < 1.40 deg (-0.40 +- 0.50)"
    base = dict(status="done", case="drum", precision="f64", skin=0.2, accuracy_error=math.nan, detail="",
                wall_per_sim_s=1.0, grain_steps_per_s=1.0, grains=280, steps_timed=10)
    rows = study.table_rows([dict(base, point="a", dt_fraction=100.0, angle_deg=21.0, angle_se_deg=0.3,
                                  uncertainty=0.3),
                             dict(base, point="b", dt_fraction=5.0, angle_deg=23.0, angle_se_deg=0.4,
                                  uncertainty=0.4)])
    assert [r["k"] for r in rows] == [5, 100]                            # the reference last
    assert rows[0]["error"] == pytest.approx(2.0) and rows[0]["uncertainty"] == pytest.approx(0.5)
    assert rows[0]["verdict"].startswith("resolved") and rows[1]["verdict"] == "reference"
