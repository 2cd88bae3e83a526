"""Grains kept in cell order: the order in memory changes, the physics and what users see do not."""
import numpy as np
import pytest

import taichi_dem as td
from helpers import converging_cluster, lattice_cluster
from taichi_dem.contacts import grain_order
from taichi_dem.model.timestep import settling_material


@pytest.mark.parametrize("periodic, axes", [((False, False, False), (1, 2, 0)),   # longest first
                                             ((False, True, False), (2, 0, 1)),    # periodic last
                                             ((True, True, False), (2, 1, 0))])
def test_cell_order_is_slabs_along_the_longest_non_periodic_axis(periodic, axes):
    rng = np.random.default_rng(1)
    position = rng.uniform(0, 1, (500, 3)) * [1.0, 4.0, 2.0]      # extents: y > z > x
    perm = grain_order.cell_order(position, 0.25, periodic)
    cells = np.floor((position[perm] - position.min(axis=0)) / 0.25).astype(int)
    a, b, c = axes
    key = cells[:, a] * 10**6 + cells[:, b] * 10**3 + cells[:, c]
    assert np.all(np.diff(key) >= 0)
    assert sorted(perm) == list(range(500))
    same_cell = np.flatnonzero(np.diff(key) == 0)
    assert np.all(perm[same_cell] < perm[same_cell + 1])           # stable within a cell


def test_permute_pairs_keeps_every_pair_once_in_its_lower_row_sorted():
    rng = np.random.default_rng(2)
    n, k = 12, 5
    pairs = {(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.3}
    count = np.zeros(n, np.int32)
    partner = np.zeros((n, k + 8), np.int32)
    xi = np.zeros((n, k + 8, 3))
    tw = np.zeros((n, k + 8))
    value = {}
    for i, j in sorted(pairs):
        s = count[i]
        count[i] += 1
        partner[i, s] = j
        xi[i, s] = rng.normal(size=3)
        tw[i, s] = rng.normal()
        value[(i, j)] = (xi[i, s].copy(), tw[i, s])
    perm = rng.permutation(n)
    new_count, new_partner, new_hist = grain_order.permute_pairs(count, partner, {"xi_t": xi, "theta_tw": tw}, perm)
    seen = set()
    for a in range(n):
        row = new_partner[a, :new_count[a]]
        assert np.all(np.diff(row) > 0) and np.all(row > a)
        for s, b in enumerate(row):
            i, j = perm[a], perm[b]              # the grains in the old numbering
            old = (min(i, j), max(i, j))
            seen.add(old)
            sign = 1.0 if i < j else -1.0        # roles swapped: xi_t turns, theta_tw does not
            np.testing.assert_array_equal(new_hist["xi_t"][a, s], sign * value[old][0])
            assert new_hist["theta_tw"][a, s] == value[old][1]
    assert seen == pairs and new_count.sum() == len(pairs)


def test_snapshots_and_errors_use_the_order_grains_were_added_in():
    rng = np.random.default_rng(3)
    pos, _, _ = lattice_cluster(4, 0.001, spacing_factor=2.5, seed=3)
    pos = pos[rng.permutation(len(pos))]
    sim = td.Simulation(effects=td.Effects(gravity=None))
    sim.add_particles(pos, radius=0.001)
    sim.build()
    assert not np.array_equal(sim._ids, np.arange(len(pos)))     # the fields are in cell order
    np.testing.assert_allclose(sim.snapshot()["position"], pos, rtol=0, atol=1e-18)
    held = sim.state.position.to_numpy() + sim.origin
    np.testing.assert_allclose(held, pos[sim._ids], rtol=0, atol=1e-18)


def resting_drum(seed, sort_every):
    """27 grains at rest in stick on the bottom of a turning drum, added in a shuffled order:
    the spring histories hold them."""
    mat = settling_material(td.Material())
    sim = td.Simulation(mat, td.Effects(rolling="sds", twisting="sds"), dt=td.dt_fraction(mat, 30),
                        sort_every=sort_every)
    drum = sim.add_wall(td.Drum(center=(0.3, 0.0, 0.0), axis=(0, 1, 0), radius=0.008, length=0.008))
    pos, vel, spin = lattice_cluster(3, mat.radius, spacing_factor=2.0, speed=0.005, seed=9)
    order = np.random.default_rng(seed).permutation(len(pos))
    sim.add_particles(pos[order] + [0.3, 0, -0.0046], velocity=vel[order], angular_velocity=spin[order])
    return sim, drum


def test_a_sort_in_mid_run_carries_every_history_with_its_pair():
    """The same run with and without a re-sort at step 4500: the pair and wall histories follow
    their grains into the new order (those of swapped pairs turned), so the two runs differ only
    by the rounding of sums taken in another order. A history dropped, or one turned the wrong
    way (xi_t, theta_r or theta_tw), moves the grains by 1e-8 m or more within 1500 steps."""
    a, drum_a = resting_drum(seed=4, sort_every=0)
    b, drum_b = resting_drum(seed=4, sort_every=0)
    for sim, drum in ((a, drum_a), (b, drum_b)):
        sim.step(4000)
        sim.set_drum_speed(drum, 6.0)
        sim.step(500)
    ids_before = b._ids.copy()
    partners_before = {(int(b._ids[i]), int(b._ids[j])) for i, j in zip(*_listed(b))}
    b._sort()
    assert not np.array_equal(b._ids, ids_before)
    partners_after = {(int(b._ids[i]), int(b._ids[j])) for i, j in zip(*_listed(b))}
    swapped = partners_before & {(j, i) for i, j in partners_after}
    assert len(swapped) >= 3                       # pairs whose grains changed roles
    for sim in (a, b):
        sim.step(1500)
    sa, sb = a.snapshot(), b.snapshot()
    assert a.touching_pairs() == b.touching_pairs() >= 10
    np.testing.assert_allclose(sb["position"], sa["position"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(sb["angular_velocity"], sa["angular_velocity"], rtol=0, atol=1e-8)
    moved = np.abs(sa["position"] - resting_drum(4, 0)[0].snapshot()["position"]).max()
    assert moved > 1e-5                            # the grains did ride up with the drum


def _listed(sim):
    count, partner = sim.pool.count.to_numpy(), sim.pool.partner.to_numpy()
    i, k = np.nonzero(np.arange(partner.shape[1])[None, :] < count[:, None])
    return i, partner[i, k]


def test_sorted_runs_resume_bit_for_bit_across_sorts(tmp_path):
    """Sorts every 300 steps; the checkpoint falls between two sorts. The resumed run sorts at
    the same steps (multiples of sort_every, whatever its rebuilds) and follows the
    uninterrupted one bit for bit."""
    a, drum = resting_drum(seed=5, sort_every=300)
    a.step(4000)
    a.set_drum_speed(drum, 6.0)
    a.step(1000)
    path = str(tmp_path / "sorted.npz")
    a.save(path)
    a.step(1300)
    b = td.Simulation.load(path)
    assert b.sort_every == 300
    np.testing.assert_array_equal(b._ids, np.load(path)["state_ids"])
    b.step(1300)
    sa, sb = a.snapshot(), b.snapshot()
    for key in ("position", "velocity", "angular_velocity", "angle"):
        np.testing.assert_array_equal(sa[key], sb[key])
    np.testing.assert_array_equal(a._ids, b._ids)


def test_sort_every_is_validated():
    with pytest.raises((ValueError, TypeError), match="sort_every"):
        td.Simulation(sort_every=-1)
    with pytest.raises(TypeError, match="sort_every"):
        td.Simulation(sort_every=2.5)


def test_a_pool_that_grows_on_the_step_of_a_sort_keeps_every_contact(monkeypatch):
    """On the CPU a team of workers rebuilds inside the step launch; when its lists do not fit,
    the host grows the pool from the lists saved before it. A re-sort due at that same step
    must come after the growth (it reads the lists): the run equals one whose pool never had
    to grow."""
    from taichi_dem.core import backend
    monkeypatch.setattr(backend, "WORKERS_FROM", 0)     # a team for these 125 grains
    step_of_growth = 2211          # the second growth of this run: checked below
    grows = converging_cluster(1, step_of_growth)
    grows.step(step_of_growth - 1)
    before = (grows.pool.capacity, grows.pool.slots)
    grows.step(1)
    assert (grows.pool.capacity, grows.pool.slots) != before, "the pool no longer grows at this step"
    grows.step(100)
    roomy = converging_cluster(32, step_of_growth)
    roomy.step(step_of_growth + 100)
    assert roomy.pool.capacity == 32                   # it never grew
    assert grows._team.workers == roomy._team.workers == 2
    a, b = grows.snapshot(), roomy.snapshot()
    for key in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(a[key], b[key]), key
    assert grows.rebuilds == roomy.rebuilds


def test_a_team_rebuilds_in_its_step_launch_with_the_host_rebuilds_bits(monkeypatch):
    """A team of CPU workers builds its first lists and the lists of every re-sort (from the
    renumbered lists in the "previous build" buffers, as a resumed run does) inside a launch of
    its step kernel, and never launches the host rebuild kernel unless its pool grows. Its run
    equals the one-worker run, whose every rebuild is the host's, to the bit; so does a team
    whose first lists outgrow a one-slot pool (the grains start touching, up to three partners
    each)."""
    from taichi.lang.kernel_impl import Kernel
    from taichi_dem.core import backend
    host_builds = []
    launch = Kernel.__call__

    def counting(kernel, *args, **kwargs):
        if kernel.func.__qualname__ == "HashGrid.build":
            host_builds.append(1)
        return launch(kernel, *args, **kwargs)
    monkeypatch.setattr(Kernel, "__call__", counting)

    def run(slots, team):
        monkeypatch.setattr(backend, "WORKERS_FROM", 0 if team else 10**9)
        host_builds.clear()
        mat = td.Material()
        pos, vel, spin = lattice_cluster(4, mat.radius, spacing_factor=2.02, speed=0.2, seed=5)
        sim = td.Simulation(mat, td.Effects(gravity=None), dt=td.dt_fraction(mat, 50),
                            contacts_per_grain=slots, sort_every=150)
        sim.add_particles(pos, velocity=vel, angular_velocity=spin)    # touching: 3 pairs a grain
        sim.step(600)
        return sim, len(host_builds)

    one, one_builds = run(32, team=False)
    team, team_builds = run(32, team=True)
    if team._team.workers < 2:
        pytest.skip("one CPU thread: no team")
    assert one._team.workers == 1 and one_builds == one.rebuilds > 5   # each one the host's
    assert team_builds == 0 and team.pool.capacity == 32
    assert team.rebuilds == one.rebuilds      # the team counts its rebuilds as the host does
    grown, grown_builds = run(1, team=True)
    assert grown.pool.capacity > 1 and grown_builds > 0        # the host grew the pool
    for other in (team, grown):
        a, b = one.snapshot(), other.snapshot()
        for key in ("position", "velocity", "angular_velocity", "angle"):
            assert np.array_equal(a[key], b[key]), key
