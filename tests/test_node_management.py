"""Tests for node removal/insertion with mass redistribution, the wall keep-out and shifting."""
import numpy as np
import pytest

from mfem_py.flow.nodes import (insertion_masses, merge_close_pairs, merge_dense,
                                mutual_close_pairs, remove_near_walls, spread_close_pairs)
from mfem_py.flow.shifting import local_spacing, shift_displacement
from mfem_py.walls import tank
from mfem_py.walls.keepout import keep_out, segment_frames


def test_mutual_pairs_are_disjoint():
    x = np.array([[0.0, 0.0], [0.1, 0.0], [0.15, 0.0], [1.0, 1.0], [1.05, 1.0]])
    i, j = mutual_close_pairs(x, np.ones(5, bool), 0.2)
    assert sorted(zip(i.tolist(), j.tolist())) == [(1, 2), (3, 4)]
    i, j = mutual_close_pairs(x, np.array([True, True, False, True, False]), 0.2)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 1)]


def test_merge_conserves_mass_momentum_and_centre():
    x = np.array([[0.0, 0.0], [0.1, 0.0], [0.15, 0.0], [1.0, 1.0]])
    v = np.array([[1.0, 0.0], [0.0, 1.0], [3.0, 0.0], [0.0, 0.0]])
    m = np.array([1.0, 2.0, 3.0, 0.0])
    fluid = np.array([True, True, True, False])
    x2, v2, p2, m2, drop = merge_close_pairs(x, v, np.zeros(4), m, fluid, 0.2, passes=3)
    keep = ~drop
    assert m2[keep].sum() == pytest.approx(6.0)
    np.testing.assert_allclose((m2[keep, None] * v2[keep]).sum(0), (m[:, None] * v).sum(0))
    np.testing.assert_allclose((m2[keep, None] * x2[keep]).sum(0), (m[:, None] * x).sum(0))
    assert drop.sum() == 2 and not drop[3]


def test_dense_nodes_merge_with_their_nearest_neighbour_once_per_pass():
    # nodes 0 and 2 are dense; both have node 1 as nearest: the shorter pair (2, 1)
    # goes first, node 0 merges in the next pass with its nearest live node, 2
    x = np.array([[0.0, 0.0], [0.3, 0.0], [0.55, 0.0], [0.9, 0.0], [5.0, 5.0], [5.1, 5.0]])
    v = np.array([[1.0, 0.0], [0.0, 1.0], [3.0, 0.0], [0.0, 2.0], [0.0, 0.0], [0.0, 0.0]])
    m = np.array([1.0, 2.0, 3.0, 1.0, 1.0, 0.0])
    fluid = np.array([True, True, True, True, True, False])
    dense = np.array([True, False, True, False, False, False])
    x2, v2, p2, m2, drop = merge_dense(x, v, np.arange(6.0), m, fluid, dense, passes=1)
    np.testing.assert_array_equal(drop, [False, False, True, False, False, False])
    assert m2[1] == 5.0
    x2, v2, p2, m2, drop = merge_dense(x, v, np.arange(6.0), m, fluid, dense, passes=2)
    np.testing.assert_array_equal(drop, [False, True, True, False, False, False])
    assert m2[0] == 6.0
    x2, v2, p2, m2, drop = merge_dense(x, v, np.arange(6.0), m, fluid,
                                       np.array([True, False, False, False, False, False]))
    np.testing.assert_array_equal(drop, [False, True, False, False, False, False])
    np.testing.assert_allclose(x2[0], (1.0 * x[0] + 2.0 * x[1]) / 3.0)
    np.testing.assert_allclose(v2[0], (1.0 * v[0] + 2.0 * v[1]) / 3.0)
    assert m2[0] == 3.0 and p2[0] == pytest.approx(2.0 / 3.0)
    keep = ~drop
    assert m2[keep].sum() == pytest.approx(m.sum())
    np.testing.assert_allclose((m2[keep, None] * v2[keep]).sum(0), (m[:, None] * v).sum(0))
    np.testing.assert_allclose((m2[keep, None] * x2[keep]).sum(0), (m[:, None] * x).sum(0))
    # the wall node (not fluid) is never a partner: node 4's nearest fluid node is 3
    x2, v2, p2, m2, drop = merge_dense(x, v, np.zeros(6), m, fluid,
                                       np.array([False, False, False, False, True, False]))
    assert drop[4] and not drop[5] and m2[3] == 2.0


def test_merging_repeats_until_no_close_pair_is_left():
    # a cluster of 7 nodes (radius 0.2): one pass leaves close pairs, the default
    # repeats until no fluid pair closer than the radius is left
    from scipy.spatial.distance import pdist
    rng = np.random.default_rng(3)
    x = np.vstack([0.05 * rng.standard_normal((7, 2)), [[1.0, 1.0]]])
    v = rng.standard_normal((8, 2))
    m = rng.random(8) + 0.5
    fluid = np.ones(8, bool)
    x1, _, _, _, drop1 = merge_close_pairs(x, v, np.zeros(8), m, fluid, 0.2, passes=1)
    x2, v2, _, m2, drop = merge_close_pairs(x, v, np.zeros(8), m, fluid, 0.2)
    keep = np.flatnonzero(~drop)
    assert pdist(x1[~drop1]).min() < 0.2 and pdist(x2[keep]).min() >= 0.2 and not drop[7]
    assert m2[keep].sum() == pytest.approx(m.sum())
    np.testing.assert_allclose((m2[keep, None] * v2[keep]).sum(0), (m[:, None] * v).sum(0))


def test_spreading_pushes_pairs_to_the_floor_about_their_mass_centre():
    # a lattice with two close pairs (one of unequal masses) and a third node near
    # one of them: after spreading no pair is closer than the floor, each pushed
    # pair's mass centre is where it was, and nothing else moved
    h = 1.0
    g = np.arange(6) * h
    x = np.column_stack([np.repeat(g, 6), np.tile(g, 6)]).astype(float)
    x = np.vstack([x, [2.45, 2.0], [4.0, 4.42], [0.0, 5.45]])
    n0 = 36
    mass = np.ones(len(x))
    mass[n0 + 1] = 3.0
    movable = np.ones(len(x), bool)
    y, moved = spread_close_pairs(x, mass, movable, 0.5 * h)
    d = np.linalg.norm(y[:, None] - y[None], axis=2) + np.eye(len(y)) * 9
    assert d.min() >= 0.5 * h * (1 - 1e-12)
    assert moved == 3
    for a, b in ((14, n0), (28, n0 + 1), (5, n0 + 2)):   # the pairs' lattice partners
        before = (mass[a] * x[a] + mass[b] * x[b]) / (mass[a] + mass[b])
        after = (mass[a] * y[a] + mass[b] * y[b]) / (mass[a] + mass[b])
        np.testing.assert_allclose(after, before, atol=1e-14)
        assert np.linalg.norm(y[a] - y[b]) == pytest.approx(0.5 * h, rel=1e-12)
    # the heavier node moved a third of its partner's distance
    assert np.linalg.norm(y[n0 + 1] - x[n0 + 1]) == pytest.approx(
        np.linalg.norm(y[28] - x[28]) / 3, rel=1e-12)
    untouched = np.setdiff1d(np.arange(len(x)), [14, 28, 5, n0, n0 + 1, n0 + 2])
    np.testing.assert_array_equal(y[untouched], x[untouched])


def test_spreading_repeats_until_no_pair_is_left_and_warns_at_its_cap(caplog):
    # a row 0.4 apart under a floor of 0.5: each push closes the next gap, so the floor
    # takes many passes (more than the ten it once had) and keeps the row's mass centre
    x = np.column_stack([np.arange(8) * 0.4, np.zeros(8)])
    y, moved = spread_close_pairs(x, np.ones(8), np.ones(8, bool), 0.5, passes=1000)
    assert np.diff(y[:, 0]).min() >= 0.5 * (1 - 1e-8) and moved > 10
    assert y[:, 0].mean() == pytest.approx(x[:, 0].mean(), rel=1e-12)
    assert not caplog.records
    with caplog.at_level("WARNING", logger="mfem_py.flow.nodes"):
        y, _ = spread_close_pairs(x, np.ones(8), np.ones(8, bool), 0.5, passes=10)
    assert np.diff(y[:, 0]).min() < 0.5 * (1 - 1e-8)
    assert "pair(s) closer than 0.5 left after 10 passes" in caplog.text


def test_spreading_keeps_pairs_that_would_end_where_they_may_not():
    x = np.array([[0.0, 0.0], [0.3, 0.0], [5.0, 0.0], [5.3, 0.0]])
    y, moved = spread_close_pairs(x, np.ones(4), np.ones(4, bool), 0.5,
                                  allowed=lambda p: p[:, 0] > -0.05)
    assert moved == 1
    np.testing.assert_array_equal(y[:2], x[:2])      # node 0 would go to x = -0.1
    np.testing.assert_allclose(y[2:], [[4.9, 0.0], [5.4, 0.0]], atol=1e-14)


def test_wall_removal_gives_mass_to_neighbours():
    x = np.array([[0.5, 0.01], [0.5, 0.1], [0.6, 0.1], [0.4, 0.1], [2.0, 2.0]])
    v = np.array([[0.0, -3.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    m = np.array([3.0, 1.0, 1.0, 1.0, 1.0])
    fl = np.ones(5, bool)
    dw = np.array([0.01, 0.1, 0.1, 0.1, 2.0])
    v2, m2, drop = remove_near_walls(x, v, m, fl, dw, 0.02, k=3)
    np.testing.assert_array_equal(drop, [True, False, False, False, False])
    assert m2[~drop].sum() == pytest.approx(m.sum())
    np.testing.assert_allclose(m2[1:4], 2.0)
    np.testing.assert_allclose((m2[:, None] * v2)[~drop].sum(0), (m[:, None] * v).sum(0))


def test_insertion_takes_the_lumped_share():
    # one triangle of area 1/2, lumped volumes 1/6 each: the centroid node takes 1/6
    mass = np.array([2.0, 2.0, 2.0])
    lumped = np.full(3, 1.0 / 6.0)
    N = np.full((1, 3), 1.0 / 3.0)
    m, new = insertion_masses(mass, lumped, np.array([[0, 1, 2]]), N, np.array([0.5]), 2)
    assert new[0] == pytest.approx(2.0 * 3 * (1 / 18) / (1 / 6))
    assert m.sum() + new.sum() == pytest.approx(6.0)
    # a node in many split elements gives at most half its mass
    m, new = insertion_masses(mass, lumped, np.array([[0, 1, 2]] * 4), np.repeat(N, 4, 0),
                              np.full(4, 0.5), 2)
    assert m.min() == pytest.approx(1.0) and m.sum() + new.sum() == pytest.approx(6.0)


def test_keep_out_reflects_and_stops_normal_motion():
    g = tank(1.0, 0.5)
    seg, inward = g.facets, g.facet_normals
    x0 = np.array([[0.5, 0.05], [0.95, 0.2], [0.5, 0.3], [0.02, 0.01]])
    x1 = np.array([[0.5, -0.03], [1.04, 0.2], [0.5, 0.2], [-0.01, -0.01]])
    v = np.array([[1.0, -2.0], [3.0, 1.0], [0.0, -1.0], [-1.0, -1.0]])
    x, u, moved = keep_out(x0, x1, v, seg, inward, 0.02)
    np.testing.assert_allclose(x[0], [0.5, 0.03])       # penetration reflected
    np.testing.assert_allclose(x[1], [0.96, 0.2])       # reflected off the right wall
    np.testing.assert_allclose(x[2], x1[2])             # well inside: untouched
    np.testing.assert_allclose(x[3], [0.02, 0.02])      # corner: the clearance from both
    np.testing.assert_allclose(u[0], [1.0, 0.0])
    np.testing.assert_allclose(u[1], [0.0, 1.0])
    np.testing.assert_allclose(u[3], [0.0, 0.0])
    np.testing.assert_array_equal(moved, [True, True, False, True])
    # above the wall top nothing is done
    x, _, moved = keep_out([[0.95, 0.6]], [[1.05, 0.6]], [[1.0, 0.0]], seg, inward, 0.02)
    assert not moved[0]


def test_segment_frames():
    t, L, n = segment_frames(np.array([[[0.0, 0.0], [2.0, 0.0]]]), [[0.0, -5.0]])
    np.testing.assert_allclose([t[0], n[0]], [[1.0, 0.0], [0.0, -1.0]])
    assert L[0] == 2.0
    with pytest.raises(ValueError):
        segment_frames(np.zeros((1, 2, 2)), [[0.0, 1.0]])


def test_shifting_vanishes_on_a_lattice_and_spreads_a_pair():
    g = np.stack(np.meshgrid(np.arange(7.0), np.arange(7.0)), -1).reshape(-1, 2) * 0.1
    inner = np.all((g > 0.15) & (g < 0.45), axis=1)
    dx = shift_displacement(g, inner, 0.1, 0.04, 0.025)
    assert np.abs(dx).max() < 1e-12
    x = g.copy()
    k = np.flatnonzero(inner)[0]
    x[k] += [0.06, 0.0]                      # 0.04 from its right neighbour
    dx = shift_displacement(x, inner, 0.1, 0.04, 0.025)
    assert dx[k, 0] < 0 and dx[k + 1, 0] > 0  # pushed apart
    assert np.linalg.norm(dx, axis=1).max() <= 0.01 + 1e-15
    h = local_spacing(g, 0.1)
    np.testing.assert_allclose(h[inner], 0.1)


def test_nodal_area_change_and_correction_rhs():
    from mfem_py.flow.volume_correction import correction_rhs, nodal_area_change
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    tri = np.array([[0, 1, 2], [1, 3, 2]])
    u = np.zeros((4, 2))
    u[3] = [0.5, 0.5]                    # node 3 moves out: triangle 2 grows by 0.5
    e = nodal_area_change(pts, tri, u)
    np.testing.assert_allclose(e, [0.0, 0.5 / 3, 0.5 / 3, 0.5 / 3])
    assert e.sum() == pytest.approx(0.5)
    fixed = np.array([False, False, False, True])
    rhs = correction_rhs(e, fixed, np.ones(4))
    assert rhs[3] == 0 and rhs.sum() == pytest.approx(-e.sum())
    # rigid motion: no change
    assert np.abs(nodal_area_change(pts, tri, np.full((4, 2), 0.3))).max() < 1e-15


def test_insertion_away_from_the_free_surface():
    # a 7 x 5 lattice (h = 1) without one interior node and one top-row node: the
    # hole in the body and the notch in the surface are both big enough to split;
    # with surface=False only the hole is (the notch has three free-surface nodes)
    from mfem_py import Tessellation
    from mfem_py.flow.nodes import insertion_sites
    g = [(i, j) for i in range(7) for j in range(5) if (i, j) not in ((3, 2), (3, 4))]
    x = np.array(g, float)
    tess = Tessellation(x, alpha=1.25, h=1.0)
    wall = np.zeros(len(x), bool)
    both = insertion_sites(tess, wall, 0.6)[0]
    body = insertion_sites(tess, wall, 0.6, surface=False)[0]
    assert len(both) == 2 and len(body) == 1
    np.testing.assert_allclose(body[0], [3.0, 2.0], atol=1e-12)   # the hole's centroid
    assert any(np.allclose(c, [3.0, 11.0 / 3.0]) for c in both)   # the notch's


def test_refinement_inserts_at_circumcentres():
    # Delaunay refinement with the size field h (insert_radius): the 7 x 5 lattice
    # without (3, 2) and (3, 4) has the hole, a square of circumradius h centred on
    # (3, 2), and the notch, a right triangle whose circumcentre is the midpoint
    # (3, 4) of its free-surface edge; R = h exactly is not "above h"
    from mfem_py import Tessellation
    from mfem_py.flow.nodes import insertion_sites
    g = [(i, j) for i in range(7) for j in range(5) if (i, j) not in ((3, 2), (3, 4))]
    x = np.array(g, float)
    tess = Tessellation(x, alpha=1.25, h=1.0)
    wall = np.zeros(len(x), bool)
    xs, groups = insertion_sites(tess, wall, 0.6, radius=0.8)
    np.testing.assert_allclose(sorted(map(tuple, xs)), [(3.0, 2.0), (3.0, 4.0)], atol=1e-12)
    tri = [gr for gr in groups if gr[1].shape[1] == 3][0]
    np.testing.assert_allclose(np.sort(tri[2][0]), [0.0, 0.5, 0.5], atol=1e-12)
    assert insertion_sites(tess, wall, 0.6, radius=1.0) is None
    assert len(insertion_sites(tess, wall, 0.6, surface=False, radius=0.8)[0]) == 1


def test_refinement_sites_keep_clear_of_every_node():
    # the circumcentre of a Delaunay element is at least its circumradius from every
    # node (an empty circumsphere), so refinement makes no close pair; the shape
    # functions at the site reproduce it (linear precision) and sum to one
    from scipy.spatial import cKDTree
    from mfem_py import Tessellation
    from mfem_py.flow.nodes import insertion_sites
    rng = np.random.default_rng(1)
    y = np.array([(i, j) for i in range(20) for j in range(12)], float)
    y += 0.3 * rng.standard_normal(y.shape)
    tess = Tessellation(y, alpha=1.25, h=1.0)
    xs, groups = insertion_sites(tess, np.zeros(len(y), bool), 0.6, radius=0.9)
    assert len(xs) > 10
    assert cKDTree(y).query(xs)[0].min() > 0.9 - 1e-9
    for rows, enodes, N, _ in groups:
        assert N.min() > -1e-9
        np.testing.assert_allclose(N.sum(axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.einsum("em,emd->ed", N, y[enodes]), xs[rows], atol=1e-9)
