"""Tests for mfem_py.gauges and mfem_py.flow.energy on constructed clouds (exact numbers)."""
import numpy as np
import pytest

from mfem_py.flow.energy import initial_node_masses, mechanical_energy, viscous_dissipation_rate
from mfem_py.gauges import (floor_connected, nearest_neighbour_distance, segment_distance,
                            spacing_statistics, wall_probe, water_level)


def test_wall_probe_interpolates_along_the_wall_and_clamps():
    y = np.array([0.2, 0.1, 0.3])  # unsorted on purpose
    pts = np.c_[np.full(3, 2.0), y]
    p = np.array([20.0, 10.0, 30.0])
    other = np.array([[1.0, 0.15]])  # not on the wall: ignored
    P = np.vstack([pts, other])
    v = np.r_[p, 1e6]
    out = wall_probe(P, v, (2.0, 0.0), (2.0, 1.0), [0.0, 0.05, 0.15, 0.3, 0.5])
    np.testing.assert_allclose(out, [10.0, 10.0, 15.0, 30.0, 30.0])
    assert np.isnan(wall_probe(other, [1.0], (2.0, 0.0), (2.0, 1.0), 0.1)[0])
    nrm = np.array([[-1.0, 0.0], [0.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])  # node 1: a corner
    np.testing.assert_allclose(wall_probe(P, v, (2.0, 0.0), (2.0, 1.0), [0.05, 0.25], normals=nrm),
                               [20.0, 25.0])
    with pytest.raises(ValueError):
        wall_probe(P, v, (2.0, 0.0), (2.0, 0.0), 0.1)


def test_water_level_highest_crossing_of_connected_fluid():
    pts = np.array([[0.0, 0.5], [1.0, 0.7], [2.0, 0.3],     # surface of the body
                    [0.0, 2.0], [1.0, 2.0]])                 # a detached drop's facet
    facets = np.array([[0, 1], [1, 2], [3, 4]])
    body = np.array([True, True, True, False, False])
    np.testing.assert_allclose(water_level(pts, facets, [0.5, 1.5, 3.0], body), [0.6, 0.5, 0.0])
    assert water_level(pts, facets, 0.5)[0] == 2.0   # the drop counts without a mask
    assert water_level(pts, facets, 0.5, body, floor_y=0.1)[0] == pytest.approx(0.5)


def test_floor_connected_ignores_links_through_walls():
    pts = np.array([[0.0, 0.0], [0.0, 0.1], [0.0, 0.2], [0.0, 5.0], [0.0, 5.1]])
    wall = np.array([True, False, False, False, False])
    edges = np.array([[0, 1], [1, 2], [3, 4], [0, 3]])
    m = floor_connected(pts, edges, wall, floor_y=0.0, band=1.5, h=0.1)
    np.testing.assert_array_equal(m, [False, True, True, False, False])


def test_spacing_statistics():
    pts = np.array([[0.5, 0.5], [0.6, 0.5], [0.5, 0.03], [0.9, 0.9]])
    wall = np.array([False, False, False, True])
    nn = nearest_neighbour_distance(pts, ~wall)
    np.testing.assert_allclose(nn, [0.1, 0.1, 0.47])
    segs = np.array([[[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]]])
    np.testing.assert_allclose(segment_distance(pts[:3], segs), [0.5, 0.5, 0.03])
    st = spacing_statistics(pts, wall, 0.1, segs, percentiles=(50,))
    assert st["nn_min"] == pytest.approx(1.0) and st["nn_p50"] == pytest.approx(1.0)
    assert st["wall_min"] == pytest.approx(0.3) and st["n_near_wall"] == 0
    assert st["n_close"] == 0


def test_masses_and_energies():
    ml = np.array([1.0, 3.0, 5.0])
    m = initial_node_masses(ml, [False, False, True], 1000.0, 8.0)
    np.testing.assert_allclose(m, [2000.0, 6000.0, 0.0])
    ke, pe = mechanical_energy(m, [[0.0, 1.0], [0.0, 2.0], [0.0, 9.0]],
                               [[1.0, 0.0], [0.0, 2.0], [9.0, 9.0]], (0.0, -10.0), floor=1.0)
    assert ke == pytest.approx(0.5 * 2000 + 0.5 * 6000 * 4)
    assert pe == pytest.approx(6000 * 10 * 1.0)
    with pytest.raises(ValueError):
        initial_node_masses(ml, [True, True, True], 1000.0, 1.0)


def test_dissipation_of_a_shear_and_a_rigid_rotation():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    tri = np.array([[0, 1, 2], [1, 3, 2]])
    shear = np.c_[pts[:, 1], np.zeros(4)]          # u = y: eps_xy = 1/2, 2 mu eps:eps = mu
    assert viscous_dissipation_rate(pts, tri, shear, 2.0) == pytest.approx(2.0)
    rot = np.c_[-pts[:, 1], pts[:, 0]]            # rigid rotation: no dissipation
    assert viscous_dissipation_rate(pts, tri, rot, 2.0) == pytest.approx(0.0, abs=1e-14)
