"""Extended Delaunay tessellation, alpha-shape and bad-input checks (docs/method.md §2.1-2.3)."""
import logging

import numpy as np
import pytest

from mfem_py import CoincidentNodesError, Tessellation
from mfem_py.geometry import jitter, lattice


def _boundary_mask(p, lo=0.0, hi=1.0):
    return np.any((np.abs(p - lo) < 1e-12) | (np.abs(p - hi) < 1e-12), axis=1)


@pytest.mark.parametrize("n", [5, 11])
def test_square_lattice_gives_its_squares(n):
    p = lattice([0, 0], [1, 1], 1 / (n - 1))
    t = Tessellation(p)
    assert t.n_elements == (n - 1) ** 2
    assert np.all(t.element_size == 4)
    assert t.n_merged == (n - 1) ** 2
    assert len(t.boundary_facets) == 4 * (n - 1)
    assert len(t.boundary_nodes) == 4 * (n - 1)
    assert t.volume == pytest.approx(1.0, rel=1e-14)
    faces = t.faces()
    assert sum(f[2] >= 0 for f in faces) == 2 * (n - 1) * (n - 2)


def test_cube_lattice_gives_its_cubes_without_false_boundary():
    p = lattice([0, 0, 0], [1, 1, 1], 0.1)  # 11^3
    t = Tessellation(p)
    # Qhull splits the 11^3 lattice into 7371 tets, 1371 of them flat (four coplanar nodes
    # of a square or rectangle); the EDT must still give the 1000 cubes (docs/method.md §2.1)
    assert len(t.simplices) == 7371 and t.flat.sum() == 1371
    assert t.n_elements == 1000
    assert np.all(t.element_size == 8)
    assert len(t.boundary_facets) == 6 * 100 * 2  # two triangles per boundary square
    assert len(t.boundary_nodes) == 11 ** 3 - 9 ** 3
    assert t.volume == pytest.approx(1.0, rel=1e-13)
    faces = t.faces()
    interior = [f for f in faces if f[2] >= 0]
    boundary = [f for f in faces if f[2] < 0]
    assert len(interior) == 3 * 10 * 10 * 9 and len(boundary) == 600
    assert all(len(f[0]) == 4 for f in faces)
    # each cube's surface is a triangulated hull: 2*8-4 = 12 triangles
    facets, owner = t.element_surface
    assert np.all(np.bincount(owner) == 12)


def test_anisotropic_box_lattice():
    p = lattice([0, 0, 0], [1, 0.5, 0.3], 0.1) * np.array([1.0, 2.5, 0.7])
    t = Tessellation(p)
    assert t.n_elements == 150 and np.all(t.element_size == 8)


@pytest.mark.parametrize("dim", [2, 3])
def test_general_position_is_plain_delaunay(dim):
    rng = np.random.default_rng(31337)
    p = rng.random((3000, dim))
    t = Tessellation(p, delta=1e-9)
    assert t.n_merged == 0 and t.flat.sum() == 0
    assert t.n_elements == len(t.simplices)
    assert np.all(t.element_size == dim + 1)
    # the default tolerance merges only groups whose nodes lie within delta * h of
    # their sphere (the mean of their robust members'; 2 delta h where two
    # sub-groups with spheres agreeing within delta h were linked), into valid elements
    t = Tessellation(p)
    assert 0 < t.n_merged < 0.1 * t.n_elements
    _assert_valid_tessellation(t, t.element_measure.sum(), None)
    c, r = t._centre, t._radius
    for e in np.flatnonzero(t.element_size > dim + 1)[:200]:
        sims = t.element_simplices(e)
        core = sims[t._core[sims]]
        dist = np.linalg.norm(t._local[t.element_nodes(e)] - c[core].mean(axis=0), axis=1)
        assert np.abs(dist - r[core].mean()).max() <= 2 * t.delta * t.h


def test_jittered_lattice_keeps_face_nodes_on_boundary():
    h = 1 / 12
    p = lattice([0, 0, 0], [1, 1, 1], h)
    onb = _boundary_mask(p)
    t = Tessellation(jitter(p, h, 0.25, fixed=onb, seed=8128))
    assert set(t.boundary_nodes) == set(np.flatnonzero(onb))
    assert t.volume == pytest.approx(1.0, rel=1e-12)
    # a flat simplex that fits no group (a face square between tetrahedra of different
    # spheres) is a zero-measure element, kept inside the domain, not on the hull
    _assert_flat_leftovers_on_hull(t, np.ones(3))


def test_flat_simplex_never_joins_two_groups():
    # Two cubes sharing a square whose diagonals disagree would fuse into a
    # 12-node element if chained through the flat tet between them.
    p = lattice([0, 0, 0], [1, 1, 1], 0.1)
    t = Tessellation(p)
    assert t.element_size.max() == 8


def test_merge_tolerance():
    # A square whose fourth node lies 1e-3 h off the circle of the other three is one
    # element at the default delta = 1e-2 h, two triangles at 1e-4 h; 0.1 h off:
    # two triangles (h = 1, the median edge, so delta is absolute here).
    for off, delta, n in ((1e-3, None, 1), (1e-3, 1e-4, 2), (0.1, None, 2), (0.0, 1e-9, 1)):
        p = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
        c = np.array([0.5, 0.5])
        p[3] = c + (p[3] - c) * (1 + off / np.linalg.norm(p[3] - c))
        kw = {} if delta is None else {"delta": delta}
        assert Tessellation(p, **kw).n_elements == n


def test_merge_tolerance_scales_with_the_shortest_edge():
    # A quadrilateral on the unit circle with one edge of 0.01 h: its fourth node 5e-3 h
    # off the circle is within delta h but not within EDGE_FACTOR delta times that edge (a
    # node off the circle by e moves the Voronoi vertex of a short edge l by about e / l,
    # and the Laplace functions dipped to -0.016 on such a quad): two triangles. 2e-4 h
    # off (e / l = 0.02) or on the circle: one element, its Laplace functions >= -delta.
    from mfem_py import Assembler
    from mfem_py.tessellation import DELTA, EDGE_FACTOR
    ang = np.array([0.0, 0.5 * np.pi, np.pi, np.pi + 0.01])
    assert 2e-4 <= EDGE_FACTOR * DELTA * 0.01 < 5e-3
    for off, n in ((5e-3, 2), (2e-4, 1), (0.0, 1)):
        p = np.c_[np.cos(ang), np.sin(ang)]
        p[3] *= 1 + off
        t = Tessellation(p, h=1.0)
        assert t.n_elements == n
        assert min(b.phi.min() for b in Assembler(t).bases("M")) >= -DELTA


def test_hull_face_sliver_takes_no_flat_simplex():
    # A 4x4x4 lattice jittered by 1e-8 h: Qhull leaves slivers of radius ~1e8 h in the
    # nearly planar hull faces; flat simplices that joined them made 5-node "polyhedra"
    # with Laplace functions from -98 to 98. Every merged element is a whole cube now.
    p = lattice([0, 0, 0], [3, 3, 3], 1.0)
    p = p + 1e-8 * np.random.default_rng(9).uniform(-1, 1, p.shape)
    t = Tessellation(p)
    merged = t.element_size > 4
    assert set(t.element_size[merged].tolist()) == {8}
    assert np.all(t.element_circumradius[merged] < 1.0)


def test_cospherical_slivers_group_order_independently():
    # Two exact 3x3x3 lattices 6 apart along the diagonal, no alpha-shape: Qhull cuts the
    # cospherical node sets of the hull between them into slivers only. Slivers whose
    # spheres agree group like robust simplices, so the elements do not depend on the
    # input order (they did when each sliver was an element of its own).
    g = lattice([0, 0, 0], [2, 2, 2], 1.0)
    p = np.r_[g, g + 6.0]
    perm = np.random.default_rng(0).permutation(len(p))
    a, b = Tessellation(p), Tessellation(p[perm])

    def elements(t, back):
        return {frozenset(back[t.element_nodes(e)].tolist()) for e in range(t.n_elements)
                if t.kept[e]}

    assert elements(a, np.arange(len(p))) == elements(b, perm)
    assert a.volume == pytest.approx(b.volume, rel=1e-12)


def test_chained_group_is_left_unmerged(caplog):
    # Radii grow by 1e-6 around a 16-gon (h = 1.11, the median edge): each pair of
    # neighbouring triangles fits within delta = 3e-6 h, but the mean circle of the
    # chain misses its end nodes by 7.5e-6 -> left unmerged, logged.
    m = 16
    ang = np.linspace(0, 2 * np.pi, m + 1)[:-1]
    r = 1 + 1e-6 * np.arange(m)
    p = np.c_[r * np.cos(ang), r * np.sin(ang)]
    with caplog.at_level(logging.INFO, logger="mfem_py.tessellation"):
        t = Tessellation(p, delta=3e-6)
    assert "chained" in caplog.text
    assert t.n_elements == len(t.simplices) == m - 2
    # a loose tolerance covers the whole chain: one 16-node polygon
    t = Tessellation(p, delta=1e-3)
    assert t.n_elements == 1 and t.element_size[0] == m


def test_alpha_shape_removes_large_elements_and_finds_free_surface():
    h = 0.1
    block = lattice([0, 0], [1, 0.5], h)
    drop = np.array([[0.5, 0.9]])  # a lone node far above
    p = np.vstack([block, drop])
    t = Tessellation(p, alpha=1.3, h=h)
    assert t.volume == pytest.approx(0.5, rel=1e-12)
    assert t.isolated[-1] and t.isolated.sum() == 1
    assert t.free_surface.sum() == 2 * 10 + 2 * 5
    t_hull = Tessellation(p)
    assert t_hull.volume > 0.5


def test_wall_only_elements_rejected_and_walls_not_free_surface():
    h = 0.1
    p = lattice([0, 0], [1, 0.3], h)
    wall = p[:, 1] < 1e-12
    t = Tessellation(p, alpha=1.3, h=h, is_wall=wall)
    assert np.all(~t.free_surface[wall])
    assert t.free_surface.sum() == 11 + 2 * 2  # top row + the sides at y = 0.1, 0.2
    # a strip of wall nodes alone keeps nothing
    t2 = Tessellation(p, alpha=1.3, h=h, is_wall=np.ones(len(p), bool))
    assert t2.volume == 0.0


def test_per_node_h():
    h = 0.1
    p = lattice([0, 0], [1, 1], h)
    t = Tessellation(p, alpha=1.3, h=np.full(len(p), h))
    assert t.volume == pytest.approx(1.0)
    t = Tessellation(p, alpha=1.3, h=np.full(len(p), h / 2))
    assert t.volume == 0.0  # R = h/sqrt(2) > 1.3 h/2


def test_boundary_sliver_filter():
    # A flat triangle (area 0.125 h^2) on top of a square: a boundary sliver
    # for sliver=0.2, kept without the filter; the interior square is kept.
    h = 1.0
    p = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 1.25]], float)
    t = Tessellation(p, alpha=10.0, h=h, sliver=0.2)
    assert t.volume == pytest.approx(1.0)
    t = Tessellation(p, alpha=10.0, h=h, sliver=None)
    assert t.volume == pytest.approx(1.125)


# ------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad, match", [
    (np.array([[0, 0], [1, 0], [np.nan, 1]]), "NaN/inf"),
    (np.array([[0, 0], [1, 0], [np.inf, 1]]), "NaN/inf"),
    (np.array([[0, 0], [1, 0]]), "at least 3"),
    (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), "at least 4"),
    (np.array([[0, 0], [1, 1], [2, 2], [3, 3]]), "collinear"),
    (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 3, 0]]), "coplanar"),
    (np.array([[0, 0], [1, 0], [0, 1], [1, 0]]), "duplicate"),
    (np.zeros((4, 4)), "dim"),
    (np.zeros(6), r"\(N, dim\)"),
    ([["a", "b"]], "numeric"),
])
def test_bad_points(bad, match):
    with pytest.raises(ValueError, match=match):
        Tessellation(bad)


def test_transposed_points_named():
    p = lattice([0, 0], [1, 1], 0.5)
    with pytest.raises(ValueError, match="not \\(dim, N\\)"):
        Tessellation(p.T)


@pytest.mark.parametrize("kw, match", [
    ({"alpha": 0.0, "h": 0.1}, "alpha"),
    ({"alpha": -1.0, "h": 0.1}, "alpha"),
    ({"alpha": 1.2}, "h .*required"),
    ({"h": 0.0}, "h must be positive"),
    ({"h": -0.1}, "h must be positive"),
    ({"h": np.ones(3)}, "per-node h"),
    ({"is_wall": np.ones(2, bool)}, "is_wall"),
])
def test_bad_parameters(kw, match):
    p = lattice([0, 0], [1, 1], 0.5)
    with pytest.raises(ValueError, match=match):
        Tessellation(p, **kw)


def test_near_coincident_nodes_reported_not_lost():
    p = lattice([0, 0], [1, 1], 0.25)
    p = np.vstack([p, p[12] + 1e-15])
    with pytest.raises(ValueError, match="coincide|duplicate"):
        Tessellation(p)
    # without the up-front checks Qhull's left-out node is still reported
    with pytest.raises(CoincidentNodesError, match="coincide"):
        Tessellation(p, validate=False)


def test_min_edge_is_the_smallest_node_distance():
    from scipy.spatial.distance import pdist
    rng = np.random.default_rng(3)
    for d in (2, 3):
        p = rng.random((300, d))
        assert Tessellation(p).min_edge == pytest.approx(pdist(p).min(), rel=1e-12)


@pytest.mark.parametrize("backend", ["qhull", "triangle"])
def test_incremental_insertion_equals_a_new_tessellation(backend):
    if backend == "triangle":
        pytest.importorskip("triangle")
    rng = np.random.default_rng(11)
    p = rng.random((400, 2))
    q = rng.random((5, 2)) * 0.8 + 0.1
    w = np.zeros(400, bool)
    w[:20] = True
    full = Tessellation(np.vstack([p, q]), alpha=1.5, h=0.05, is_wall=np.r_[w, [False] * 5],
                        delaunay="qhull")
    inc = Tessellation(p, alpha=1.5, h=0.05, is_wall=w, incremental=True,
                       delaunay=backend).add_points(q)
    assert inc.backend == backend
    key = lambda t: sorted(map(tuple, np.sort(t.simplices, axis=1).tolist()))
    assert key(inc) == key(full)
    assert np.array_equal(inc.kept[np.argsort(inc.element_centroid[:, 0])],
                          full.kept[np.argsort(full.element_centroid[:, 0])])
    assert inc.volume == pytest.approx(full.volume, rel=1e-14)
    assert np.array_equal(inc.free_surface, full.free_surface)
    with pytest.raises(ValueError, match="incremental"):
        Tessellation(p).add_points(q)


def _element_sets(t):
    return sorted(tuple(t.element_node_index[a:b]) for a, b in
                  zip(t.element_ptr[:-1], t.element_ptr[1:]))


def _kept_sets(t):
    return sorted(tuple(t.element_node_index[t.element_ptr[e]:t.element_ptr[e + 1]])
                  for e in np.flatnonzero(t.kept))


@pytest.mark.parametrize("jit", [0.0, 0.2])
def test_triangle_and_qhull_give_the_same_edt(jit):
    """The EDT merges cospherical groups, so it does not depend on how the backend
    triangulated them: same elements, same alpha-shape, same free surface."""
    pytest.importorskip("triangle")
    h = 0.05
    p = lattice([0, 0], [1, 0.6], h)
    wall = (p[:, 1] < 1e-12) | (p[:, 0] < 1e-12) | (p[:, 0] > 1 - 1e-12)
    if jit:
        p = jitter(p, h, jit, fixed=wall, seed=5)
    kw = dict(alpha=1.25, h=h, is_wall=wall)
    tq = Tessellation(p, delaunay="qhull", **kw)
    tt = Tessellation(p, delaunay="triangle", **kw)
    assert tq.backend == "qhull" and tt.backend == "triangle" and tt.delaunay is None
    assert _element_sets(tt) == _element_sets(tq)
    assert _kept_sets(tt) == _kept_sets(tq)
    assert np.array_equal(tt.free_surface, tq.free_surface)
    assert tt.volume == pytest.approx(tq.volume, rel=1e-13)
    assert tt.min_edge == pytest.approx(tq.min_edge, rel=1e-14)
    if not jit:
        assert tt.n_elements == 20 * 12 and np.all(tt.element_size == 4)


def test_triangle_backend_locates_points_like_qhull():
    pytest.importorskip("triangle")
    from mfem_py import locate
    rng = np.random.default_rng(8)
    p = rng.random((500, 2))
    x = rng.uniform(-0.1, 1.1, (300, 2))
    tq, tt = Tessellation(p, delaunay="qhull"), Tessellation(p, delaunay="triangle")
    eq, et = locate(tq, x), locate(tt, x)
    assert np.array_equal(eq < 0, et < 0) and (eq < 0).any()
    # same element (general position: elements are the triangles) by node set
    inside = eq >= 0
    sq = np.sort(tq.simplices[tq.find_simplex(x[inside])], axis=1)
    st = np.sort(tt.simplices[tt.find_simplex(x[inside])], axis=1)
    assert np.array_equal(sq, st)


def test_triangle_backend_reports_coincident_and_collinear_nodes():
    pytest.importorskip("triangle")
    p = lattice([0, 0], [1, 1], 0.25)
    for q in (np.vstack([p, p[12]]), np.vstack([p, p[12] + 1e-15])):
        with pytest.raises(CoincidentNodesError, match="coincide"):
            Tessellation(q, validate=False, delaunay="triangle")
    line = np.c_[np.linspace(0, 1, 7), np.linspace(0, 2, 7)]
    with pytest.raises(ValueError, match="collinear"):
        Tessellation(line, validate=False, delaunay="triangle")


def test_delaunay_backend_choice():
    from mfem_py.tessellation import delaunay_backend
    p = lattice([0, 0], [1, 1], 0.25)
    with pytest.raises(ValueError, match="backend must be one of"):
        Tessellation(p, delaunay="cgal")
    with pytest.raises(ValueError, match="2-D only"):
        delaunay_backend(3, "triangle")
    assert delaunay_backend(3) == "qhull"
    assert Tessellation(p, qhull_options="Qbb Qc Qz Q12 Qt").backend == "qhull"
    try:
        import triangle  # noqa: F401
    except ImportError:
        assert delaunay_backend(2) == "qhull"
        with pytest.raises(ValueError, match="pip install"):
            delaunay_backend(2, "triangle")
    else:
        assert delaunay_backend(2) == "triangle"
        with pytest.raises(ValueError, match="qhull_options"):
            Tessellation(p, delaunay="triangle", qhull_options="Qt")


def test_pair_components_match_scipy():
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    from mfem_py.tessellation import _pair_components
    rng = np.random.default_rng(21)
    for m, k in ((10, 4), (200, 150), (500, 700)):
        a, b = rng.integers(0, m, k), rng.integers(0, m, k)
        n, lab = _pair_components(a, b, m)
        nr, ref = connected_components(sp.coo_matrix((np.ones(k), (a, b)), shape=(m, m)),
                                       directed=False)
        assert n == nr and np.array_equal(lab, ref)
    # a long chain needs the pointer jumping to finish quickly
    m = 1000
    perm = rng.permutation(m)
    n, lab = _pair_components(perm[:-1], perm[1:], m)
    assert n == 1 and np.all(lab == 0)


# ------------------------------------------------- clouds far from the origin
def _offset_cloud(dim, n=300, seed=1):
    """Random interior points, random points on every face, the corners of the unit box."""
    rng = np.random.default_rng(seed)
    parts = [rng.uniform(0.02, 0.98, (n, dim)), lattice(np.zeros(dim), np.ones(dim), 1.0)]
    for k in range(dim):
        for v in (0.0, 1.0):
            q = rng.uniform(0.02, 0.98, (int(n ** ((dim - 1) / dim)), dim))
            q[:, k] = v
            parts.append(q)
    return np.concatenate(parts)


@pytest.mark.parametrize("dim, backend", [(2, "qhull"), (2, "triangle"), (3, "qhull")])
def test_offset_cloud_same_elements_and_poisson_error(dim, backend):
    """A tank at real-world coordinates: the same cloud shifted by 0, 1e3, 1e6 gives
    the same elements and the same Poisson error, to the round-off of the shifted
    coordinates themselves (ulp(offset), relative C eps |offset| / h)."""
    if backend == "triangle":
        pytest.importorskip("triangle")
    from mfem_py import Assembler, solve_dirichlet
    p0 = _offset_cloud(dim)
    onb = _boundary_mask(p0)

    def u_ex(x):
        return np.prod(np.sin(np.pi * x), axis=1)

    def grad_ex(x):
        s, c = np.sin(np.pi * x), np.cos(np.pi * x)
        return np.stack([np.pi * c[:, k] * np.prod(np.delete(s, k, 1), 1) for k in range(dim)], 1)

    ref = None
    for off in (0.0, 1e3, 1e6):
        p = p0 + off
        t = Tessellation(p, delaunay=backend)
        assert t.points is not p0 and np.array_equal(t.points, p)  # caller's coordinates
        A = Assembler(t)
        b = A.load(lambda x: dim * np.pi ** 2 * u_ex(x - off))
        u, _ = solve_dirichlet(A.K(), b, onb, 0.0, rtol=1e-13)
        err = A.error_norms(u, lambda x: u_ex(x - off), lambda x: grad_ex(x - off))
        if ref is None:
            ref, h = (_element_sets(t), err), t.h
            assert t.volume == pytest.approx(1.0, rel=1e-13)
            continue
        assert _element_sets(t) == ref[0]
        assert t.volume == pytest.approx(1.0, rel=1e-13)
        bound = 10 * np.finfo(float).eps * off / h  # measured: up to 1.5 eps off / h
        assert abs(err[0] / ref[1][0] - 1) < bound
        assert abs(err[1] / ref[1][1] - 1) < bound
        # later uses of the Delaunay object shift their input the same way
        x = p0[:50] * 0.9 + 0.05
        s = t.find_simplex(x + off)
        assert np.all(s >= 0)
        bary_ok = _inside(t.points[t.simplices[s]] - off, x)
        assert np.all(bary_ok)


def _inside(verts, x, tol=1e-9):
    from mfem_py import barycentric
    lam, _ = barycentric(x, verts)
    return np.all(lam >= -tol, axis=1)


def test_offset_cloud_far_from_origin_not_coincident():
    p = np.random.default_rng(1).random((300, 3))
    n0 = Tessellation(p).n_elements
    for off in (1e5, 1e6):  # was: 1744 elements at 1e5, CoincidentNodesError at 1e6
        assert Tessellation(p + off).n_elements == n0


@pytest.mark.parametrize("backend", ["qhull", "triangle"])
def test_offset_add_points_and_probe(backend):
    if backend == "triangle":
        pytest.importorskip("triangle")
    from mfem_py import evaluate
    rng = np.random.default_rng(11)
    off = np.array([3e5, -7e5])
    p, q = rng.random((400, 2)), rng.random((5, 2)) * 0.8 + 0.1
    inc = Tessellation(p + off, incremental=True, delaunay=backend).add_points(q + off)
    ref = Tessellation(np.vstack([p, q]), delaunay="qhull")
    assert _element_sets(inc) == _element_sets(ref)
    # a linear field is reproduced at probes in the caller's coordinates
    x = rng.uniform(0.1, 0.9, (40, 2))
    u = inc.points @ np.array([2.0, -1.0])
    got = evaluate(inc, u, x + off)
    assert np.allclose(got, (x + off) @ np.array([2.0, -1.0]), rtol=0, atol=1e-6)


def test_complex_coordinates_refused():
    p = lattice([0, 0], [1, 1], 0.5).astype(complex)
    with pytest.raises(ValueError, match="real"):
        Tessellation(p)
    with pytest.raises(ValueError, match="real"):
        Tessellation(p.real).find_simplex(p[:2] + 1j)


# --------------------------------------------------------------- near-lattices
def _near_lattice(dim, n, spacing, amplitude, seed):
    """Box lattice of ``n`` cells a side, spacings ``spacing`` (dim,), interior nodes
    moved by ``amplitude`` times the smallest spacing in a random direction."""
    p = lattice(np.zeros(dim), np.full(dim, float(n)), 1.0) * np.asarray(spacing)
    size = n * np.asarray(spacing)
    onb = np.any((np.abs(p) < 1e-12) | (np.abs(p - size) < 1e-12), axis=1)
    d = np.random.default_rng(seed).normal(size=p.shape)
    d /= np.linalg.norm(d, axis=1)[:, None]
    d[onb] = 0.0
    return p + amplitude * min(spacing) * d, float(np.prod(size)), size


def _assert_flat_leftovers_on_hull(t, size):
    """Elements without measure are single flat simplices, as many as
    :attr:`n_flat_unassigned`; those on a face of the box ``[0, size]`` are not kept,
    the others are (no hole inside the domain)."""
    zero = np.flatnonzero(t.element_measure <= 1e-10 * t.element_measure.mean())
    assert len(zero) == t.n_flat_unassigned
    assert np.all(t.element_size[zero] == t.dim + 1)
    for e in zero:
        x = t.points[t.element_nodes(e)]
        on_face = np.any(np.all(np.abs(x) < 1e-12, axis=0)
                         | np.all(np.abs(x - size) < 1e-12, axis=0))
        assert t.kept[e] != on_face


def _assert_valid_tessellation(t, volume, size):
    """Every element a closed polygon / polyhedron, measures summing to the hull's, every
    interior face shared by exactly two elements (hull faces by one)."""
    dim = t.dim
    assert t.element_measure.sum() == pytest.approx(volume, rel=1e-12)
    if size is not None:
        _assert_flat_leftovers_on_hull(t, size)
    facets, owner = t.element_surface
    F = np.bincount(owner, minlength=t.n_elements)
    assert np.array_equal(F, t.element_size if dim == 2 else 2 * t.element_size - 4)
    glob = np.sort(t.element_node_index[t.element_ptr[owner][:, None] + facets], axis=1)
    _, inv, cnt = np.unique(glob, axis=0, return_inverse=True, return_counts=True)
    assert cnt.max() == 2
    if size is not None:  # faces seen by one element only lie on the box's faces
        pts = t.points[glob[cnt[inv.ravel()] == 1]]             # (Fh, dim, dim)
        on_face = np.any(np.all((np.abs(pts) < 1e-12)
                                | (np.abs(pts - size) < 1e-12 * size.max()), axis=1), axis=1)
        assert np.all(on_face)
    if dim == 3:  # each element's surface: every edge on exactly two of its triangles
        e = np.sort(np.concatenate([facets[:, [0, 1]], facets[:, [1, 2]], facets[:, [0, 2]]]), 1)
        _, c = np.unique(np.c_[np.tile(owner, 3), e], axis=0, return_counts=True)
        assert np.all(c == 2)


from hypothesis import given, strategies as st  # noqa: E402


@given(dim=st.sampled_from([2, 3]), n=st.integers(2, 5),
       stretch=st.lists(st.floats(0.5, 2.0), min_size=3, max_size=3),
       log_amp=st.floats(-14, np.log10(0.3)), seed=st.integers(0, 2 ** 16))
def test_near_lattice_gives_valid_tessellation(dim, n, stretch, log_amp, seed):
    """Near-lattices at every jitter from round-off to 0.3 h: a valid tessellation, an
    assembled stiffness with zero row sums, and every cell one element (no slivers, no
    locking) for jitter up to 1e-3 h."""
    from mfem_py import stiffness
    spacing = np.array(stretch[:dim]) / n
    amp = 10.0 ** log_amp
    p, vol, size = _near_lattice(dim, n, spacing, amp, seed)
    t = Tessellation(p)
    _assert_valid_tessellation(t, vol, size)
    K = stiffness(t)
    assert abs(K.sum(axis=1)).max() < 1e-9 * abs(K).max()
    if amp <= 1e-3:
        assert t.n_elements == n ** dim and np.all(t.element_size == 2 ** dim)


@pytest.mark.parametrize("amp", [1e-12, 1e-11, 1e-9])
def test_issue_near_lattice_example(amp):
    # the 4^3 lattice of the issue (interior nodes moved by 1e-12 .. 1e-9 h) and 12^3
    from mfem_py import stiffness
    for n, seed in ((3, 1), (11, 1), (11, 7)):
        h = 1 / n
        p = lattice([0, 0, 0], [1, 1, 1], h)
        onb = np.any((p == 0) | (p == 1), 1)
        d = np.random.default_rng(seed).normal(size=p.shape)
        d /= np.linalg.norm(d, axis=1)[:, None]
        d[onb] = 0
        t = Tessellation(p + amp * h * d)
        _assert_valid_tessellation(t, 1.0, np.ones(3))
        assert t.n_elements == n ** 3 and np.all(t.element_size == 8)
        stiffness(t)


def _blob(x0, n=5):
    g = np.arange(n, dtype=float)
    return np.column_stack([np.repeat(g, n) + x0, np.tile(g, n)])


def test_contact_rule_keeps_a_gap_between_blobs_that_were_apart():
    # two 5x5 lattice blobs (h = 1) 1.6 apart: the plain alpha test (1.25) bridges
    # the gap with elements of R ~ 0.94 h; blobs that were 3 apart at the previous
    # step make those elements new contacts, which alpha_contact = 0.9 refuses,
    # while a cloud measured against its own kept pairs keeps everything
    from mfem_py.flow.contact import ContactRule, kept_edges
    ids = np.arange(50) + 100
    before = Tessellation(np.vstack([_blob(0.0), _blob(7.0)]), alpha=1.25, h=1.0)
    edges = kept_edges(before, ids)
    now = np.vstack([_blob(0.0), _blob(5.6)])
    plain = Tessellation(now, alpha=1.25, h=1.0)
    ruled = Tessellation(now, alpha=1.25, h=1.0, keep=ContactRule(0.9, edges, ids))
    assert plain.volume == pytest.approx(32.0 + 1.6 * 4.0, rel=1e-12)
    assert ruled.volume == pytest.approx(32.0, rel=1e-12)
    own = Tessellation(now, alpha=1.25, h=1.0,
                       keep=ContactRule(0.9, kept_edges(plain, ids), ids))
    np.testing.assert_array_equal(own.kept, plain.kept)
    empty = Tessellation(now, alpha=1.25, h=1.0,
                         keep=ContactRule(0.9, np.zeros((0, 2), int), ids))  # no memory
    np.testing.assert_array_equal(empty.kept, plain.kept)
