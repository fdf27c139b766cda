"""Level-set filter of the alpha-shape (mfem_py.flow.levelset)."""
import numpy as np
import pytest

from mfem_py import Tessellation
from mfem_py.flow.levelset import LevelSetFilter, advected_domain, signed_distance


def _lattice(x0, n=5):
    g = np.arange(n, dtype=float)
    return np.column_stack([np.repeat(g, n) + x0, np.tile(g, n)])


def test_signed_distance_of_a_square_is_negative_inside_and_exact():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    simp = np.array([[0, 1, 2], [0, 2, 3]])
    x = np.array([[0.5, 0.5], [2.0, 0.5], [0.5, -0.3], [0.9, 0.5], [2.0, 2.0]])
    np.testing.assert_allclose(signed_distance(pts, simp, x),
                               [-0.5, 1.0, 0.3, -0.1, np.sqrt(2.0)], atol=1e-14)
    # a flat (degenerate) simplex contains nothing, and no simplex means no fluid
    assert signed_distance(pts, np.array([[0, 1, 1]]), x[:1])[0] > 0
    assert np.all(np.isinf(signed_distance(pts, np.zeros((0, 3), int), x)))


def test_lookup_finds_positions_and_flags_absent_values():
    from mfem_py.flow.contact import lookup
    np.testing.assert_array_equal(lookup([40, 10, 30], [[30, 99], [40, 10]]), [[2, -1], [0, 1]])
    np.testing.assert_array_equal(lookup([], [1, 2]), [-1, -1])


def test_barycentric_coordinates_are_nan_in_a_flat_simplex():
    from mfem_py.flow.nodes import _barycentric
    verts = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]])
    lam = _barycentric(verts, np.array([[0.25, 0.5], [0.5, 0.0]]))
    np.testing.assert_allclose(lam[0], [0.25, 0.25, 0.5], atol=1e-15)
    assert np.all(np.isnan(lam[1]))


def test_advected_domain_maps_ids_and_leaves_out_simplices_of_lost_nodes():
    ids = np.array([40, 10, 30, 20])  # current node i has id ids[i]
    simplex_ids = np.array([[10, 20, 30], [20, 30, 99], [40, 10, 20]])  # 99 is gone
    np.testing.assert_array_equal(advected_domain(simplex_ids, ids), [[1, 3, 2], [0, 1, 3]])
    assert advected_domain(simplex_ids, np.zeros(0, int)).shape == (0, 3)


def test_band_drops_the_bridge_over_a_gap_the_last_step_did_not_have():
    # two 5x5 lattice blobs (h = 1) 1.6 apart: the plain alpha test (1.25) bridges the gap,
    # whose elements' centroids lie 0.53 h outside either blob; blobs that were 3 apart at the
    # previous step make the filter (band 0.25) drop them, while a cloud measured against its
    # own previous fluid, or with no memory, keeps exactly the plain alpha-shape
    ids = np.arange(50) + 100
    before = Tessellation(np.vstack([_lattice(0.0), _lattice(7.0)]), alpha=1.25, h=1.0)
    old = ids[before.simplices[before.kept_simplices]]
    now = np.vstack([_lattice(0.0), _lattice(5.6)])
    plain = Tessellation(now, alpha=1.25, h=1.0)
    ruled = Tessellation(now, alpha=1.25, h=1.0, keep=LevelSetFilter(0.25, None, old, ids))
    assert plain.volume == pytest.approx(32.0 + 1.6 * 4.0, rel=1e-12)
    assert ruled.volume == pytest.approx(32.0, rel=1e-12)
    own = ids[plain.simplices[plain.kept_simplices]]
    for memory in (own, np.zeros((0, 3), int)):
        t = Tessellation(now, alpha=1.25, h=1.0, keep=LevelSetFilter(0.25, 1.0, memory, ids))
        np.testing.assert_array_equal(t.kept, plain.kept)


def test_depth_keeps_a_hole_the_alpha_test_opens_deep_in_the_old_fluid():
    # a 9x9 lattice without its central 3x3 nodes: the alpha test drops part of the hole; the
    # previous fluid was the whole block (two triangles on its corners), and the hole lies 2 h
    # inside it, so depth = 1 keeps it and the block's area is whole again
    pts = _lattice(0.0, n=9)
    pts = pts[~np.all(np.abs(pts - 4.0) <= 1.0, axis=1)]
    ids = np.arange(len(pts))
    corners = [int(np.flatnonzero(np.all(pts == c, axis=1))[0])
               for c in ([0, 0], [8, 0], [8, 8], [0, 8])]
    old = np.array([[corners[0], corners[1], corners[2]], [corners[0], corners[2], corners[3]]])
    plain = Tessellation(pts, alpha=1.25, h=1.0)
    assert plain.volume < 64.0 - 1.0
    band_only = Tessellation(pts, alpha=1.25, h=1.0, keep=LevelSetFilter(0.5, None, old, ids))
    np.testing.assert_array_equal(band_only.kept, plain.kept)
    filled = Tessellation(pts, alpha=1.25, h=1.0, keep=LevelSetFilter(0.5, 1.0, old, ids))
    assert filled.volume == pytest.approx(64.0, rel=1e-12)
    assert not filled.free_surface[np.all(np.abs(pts - 4.0) <= 2.0, axis=1)].any()


def test_a_keep_rule_adds_only_valid_elements():
    # a rule that returns True everywhere keeps no element made only of wall nodes
    under = np.column_stack([np.arange(4) + 0.5, np.full(4, -0.7)])  # a wall with a notch
    pts = np.vstack([_lattice(0.0), under, [[2.0, 6.5]]])
    is_wall = pts[:, 1] <= 0.0
    t = Tessellation(pts, alpha=1.25, h=1.0, is_wall=is_wall,
                     keep=lambda tess, kept: np.ones_like(kept))
    wall_only = np.array([is_wall[t.element_nodes(e)].all() for e in range(t.n_elements)])
    assert wall_only.any() and not (t.kept & wall_only).any()
    assert t.kept[~wall_only].all()  # the rest, the far node's elements too
    assert t.volume > Tessellation(pts, alpha=1.25, h=1.0, is_wall=is_wall).volume


def test_the_filter_refuses_3d():
    # called directly (the flow solver refuses it earlier: tests/test_flow.py)
    g = np.arange(3, dtype=float)
    cube = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    t = Tessellation(cube, alpha=1.25, h=1.0)
    with pytest.raises(ValueError, match="2-D"):
        LevelSetFilter(0.5, None, np.zeros((1, 4), int), np.arange(len(cube)))(t, t.kept)
