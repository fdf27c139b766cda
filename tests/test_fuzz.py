"""Property tests of the tessellation and the shape functions over generated clouds.

Clouds: uniform random, lattices with jitter of any amplitude (0 to 0.6 h), clusters, two
separate blobs and thin layers (two nodes thick, or random in a slab), in 2-D and 3-D, with
either Delaunay backend in 2-D. The invariants are checked with independent computations:

* the kept elements' measure equals the divergence-theorem measure of the boundary facets
  found here from the kept simplices (and scipy ``ConvexHull``'s volume with ``alpha=None``);
* interior facets match in pairs, and the facets that do not are the tessellation's
  boundary facets;
* permuting the input changes nothing beyond round-off (for jitter outside
  ``[delta/10, 10 delta]``, where the EDT merge is a threshold decision);
* on every kept element the shape functions form a partition of unity, reproduce linear
  fields (values and gradients) and are non-negative (down to -delta on groups merged within
  the EDT tolerance); the quadrature measure is the volume (less the flat simplices', which
  have no quadrature).

The default suite runs a few hundred examples; ``-m slow`` runs 10,000 of each property; the failing
examples found on the way are kept in :data:`FIXED`. A boundary facet
is oriented by the opposite node of its simplex, or by its element's centroid where that node
lies in the facet's plane within round-off (flat simplices).
"""
from math import factorial

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from mfem_py import Assembler, Tessellation
from mfem_py.tessellation import DELTA, FLAT_TOL, _triangle_module

KINDS = ("random", "lattice", "clustered", "blobs", "layer", "slab")
#: Jitter amplitudes (times h): zero, round-off, near-lattices, around the EDT tolerance
#: (``DELTA`` h), and up to beyond a lattice cell.
AMPLITUDES = (0.0, 1e-15, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-5, 1e-3, 3e-3, 0.01, 0.03,
              0.1, 0.3, 0.6)
#: Linear precision of the Laplace functions, checked to 1e-6 (h = 1); their lower bound on a
#: group merged within the EDT tolerance is -delta (:data:`DELTA`).
SHAPE_TOL = 1e-6
BACKENDS = ("qhull", "triangle") if _triangle_module() is not None else ("qhull",)


def cloud(dim, kind, seed, size, amplitude):
    """The points (spacing h = 1) of a generated cloud; deterministic in its arguments."""
    rng = np.random.default_rng(seed)
    if kind == "random":
        return rng.random((size * (dim + 1), dim)) * size ** (1 / dim) * 2
    if kind == "clustered":
        centres = rng.random((3, dim)) * 6
        pts = centres[rng.integers(0, 3, size * 4)] + rng.normal(0, 0.8, (size * 4, dim))
        return pts
    if kind == "slab":
        pts = rng.random((size * 4, dim)) * 8
        pts[:, -1] *= rng.uniform(0.02, 0.2)
        return pts
    shape = {"lattice": (size,) * dim, "blobs": (3,) * dim, "layer": (size + 1,) * (dim - 1)
             + (2,)}[kind]
    grid = np.stack(np.meshgrid(*[np.arange(k, dtype=float) for k in shape], indexing="ij"),
                    axis=-1).reshape(-1, dim)
    if kind == "blobs":
        grid = np.concatenate([grid, grid + 6.0])
    return grid + amplitude * rng.uniform(-1, 1, grid.shape)


def in_band(amplitude):
    """Jitter around the EDT tolerance, ``[DELTA / 10, 10 DELTA] h``, where merging a group is
    a threshold decision that the input order may tip."""
    return DELTA / 10 <= amplitude <= 10 * DELTA


@st.composite
def specs(draw, dims=(2, 3)):
    """``(dim, kind, seed, size, amplitude, backend, alpha)`` of a cloud and its tessellation."""
    dim = draw(st.sampled_from(dims))
    kind = draw(st.sampled_from(KINDS))
    size = draw(st.integers(2, 7 if dim == 2 else 4))
    amp = draw(st.sampled_from(AMPLITUDES)) if kind in ("lattice", "blobs", "layer") else 0.0
    backend = draw(st.sampled_from(BACKENDS)) if dim == 2 else "qhull"
    alpha = draw(st.sampled_from([None, 1.25, 2.0]))
    return dim, kind, draw(st.integers(0, 2 ** 32 - 1)), size, amp, backend, alpha


def _tessellate(points, backend, alpha):
    return Tessellation(points, alpha=alpha, h=1.0 if alpha else None, delaunay=backend)


# ----------------------------------------------------------------------------- the checks

def _facets(simplices, dim):
    """Every facet of every simplex (sorted node tuples), with its simplex and opposite node."""
    d1 = dim + 1
    local = np.array([[j for j in range(d1) if j != i] for i in range(d1)])
    fac = np.sort(simplices[:, local], axis=2).reshape(-1, dim)
    owner = np.repeat(np.arange(len(simplices)), d1)
    return fac, owner


def _normals(pts, fac):
    """Facet normals whose length is the facet's measure (2-D: length, 3-D: area)."""
    if pts.shape[1] == 2:
        t = pts[fac[:, 1]] - pts[fac[:, 0]]
        return np.c_[t[:, 1], -t[:, 0]]
    return 0.5 * np.cross(pts[fac[:, 1]] - pts[fac[:, 0]], pts[fac[:, 2]] - pts[fac[:, 0]])


def _measures(pts, simplices):
    e = pts[simplices[:, 1:]] - pts[simplices[:, :1]]
    return np.abs(np.linalg.det(e)) / factorial(pts.shape[1])


def _lmax(pts, simplices):
    v = pts[simplices]
    return np.max(np.linalg.norm(v[:, :, None] - v[:, None], axis=-1), axis=(1, 2))


def check_tessellation(tess):
    """The invariants of one tessellation (see the module docstring)."""
    pts, dim = tess.points, tess.dim
    lab = tess.simplex_element
    kept_s = np.flatnonzero(tess.kept[lab])
    fac, owner = _facets(tess.simplices[kept_s], dim)
    uniq, inv, count = np.unique(fac, axis=0, return_inverse=True, return_counts=True)
    assert count.max() <= 2, "a facet shared by more than two kept simplices"
    bnd = count[inv.ravel()] == 1
    mine = {tuple(f) for f in fac[bnd]}
    theirs = {tuple(f) for f in np.sort(tess.boundary_facets, axis=1)}
    assert mine == theirs, "boundary facets differ from the unpaired facets"
    # divergence theorem, each facet oriented away from the opposite node of its simplex (the
    # centroid of its element where that node lies in the facet's plane within round-off)
    simp = kept_s[owner[bnd]]
    fb = fac[bnd]
    n = _normals(pts, fb)
    opposite = pts[tess.simplices[simp]].sum(axis=1) - pts[fb].sum(axis=1)
    side = np.einsum("nd,nd->n", n, pts[fb[:, 0]] - opposite)
    scale = np.linalg.norm(n, axis=1) * np.linalg.norm(pts[fb[:, 0]] - opposite, axis=1)
    for k in np.flatnonzero(np.abs(side) <= 1e-11 * scale):
        c = pts[np.unique(tess.simplices[lab == lab[simp[k]]])].mean(axis=0)
        side[k] = n[k] @ (pts[fb[k, 0]] - c)
    n *= np.where(side < 0, -1.0, 1.0)[:, None]
    v_div = float(np.einsum("nd,nd->n", pts[fb[:, 0]], n).sum()) / dim
    v_simplex = float(_measures(pts, tess.simplices[kept_s]).sum())
    # simplices below FLAT_TOL lmax^d count as flat (zero measure): each may shift the
    # measures below by that much
    lmax = _lmax(pts, tess.simplices)
    tol = 1e-9 * float(np.ptp(pts, axis=0).prod()) + FLAT_TOL * float(np.sum(lmax ** dim))
    assert abs(v_div - tess.volume) <= tol, (v_div, tess.volume)
    assert abs(v_simplex - tess.volume) <= tol, (v_simplex, tess.volume)
    if tess.alpha is None:
        assert abs(ConvexHull(pts).volume - tess.volume) <= tol


def check_order_independence(points, backend, alpha, seed):
    a = _tessellate(points, backend, alpha)
    perm = np.random.default_rng(seed).permutation(len(points))
    b = _tessellate(points[perm], backend, alpha)
    assert abs(a.volume - b.volume) <= 1e-10 * max(a.volume, 1.0)

    def elements(t, back):
        return {frozenset(back[t.element_nodes(e)].tolist()) for e in np.flatnonzero(t.kept)}

    assert elements(a, np.arange(len(points))) == elements(b, perm)
    fs = np.zeros(len(points), bool)
    fs[perm] = b.free_surface
    assert np.array_equal(a.free_surface, fs)


def check_shape_functions(tess):
    """Partition of unity, linear precision, gradient identities and bounds at every
    quadrature point of every kept element."""
    pts, dim = tess.points, tess.dim
    measure = 0.0
    for b in Assembler(tess).bases("M"):
        phi, dphi, xq = b.phi, b.dphi, b.xq            # (m, ne, nq), (m, d, ne, nq), (d, ...)
        xn = np.transpose(pts[b.element_dofs], (0, 2, 1))[..., None]   # (m, d, ne, 1)
        assert np.allclose(phi.sum(axis=0), 1.0, rtol=0, atol=1e-12)
        # a group merged within delta h is not exactly cospherical: its Laplace functions
        # keep linear precision but may dip below zero, by at most delta (h = 1 here)
        assert phi.min() >= -DELTA and phi.max() <= 1 + DELTA
        assert np.allclose(np.einsum("mnq,mdnq->dnq", phi, xn), xq, rtol=0, atol=SHAPE_TOL)
        big = np.abs(dphi).max(axis=(0, 1)) * (1 + np.abs(xn).max(axis=(0, 1)))
        assert np.all(np.abs(dphi.sum(axis=0)) <= 1e-10 * big)
        grad_x = np.einsum("mdnq,menq->denq", xn, dphi)   # d x_e / d x_d = I
        eye = np.eye(dim)[:, :, None, None]
        assert np.all(np.abs(grad_x - eye) <= SHAPE_TOL * big)
        measure += float(b.dx.sum())
    # the quadrature skips the flat simplices, each of measure <= FLAT_TOL lmax^d by definition
    flat = tess.flat & tess.kept[tess.simplex_element]
    skipped = FLAT_TOL * float(np.sum(_lmax(pts, tess.simplices[flat]) ** dim))
    assert abs(measure - tess.volume) <= 1e-12 * max(tess.volume, 1.0) + skipped


def run_spec(spec, shapes=False, order=None):
    """Tessellate the cloud of ``spec`` and check it (and its shape functions); the order
    check runs when ``order`` says so (default: outside the threshold band)."""
    dim, kind, seed, size, amp, backend, alpha = spec
    points = cloud(dim, kind, seed, size, amp)
    tess = _tessellate(points, backend, alpha)
    if not tess.kept.any():
        return tess
    check_tessellation(tess)
    if order is None:
        order = not in_band(amp)
    if order:
        check_order_independence(points, backend, alpha, seed)
    if shapes:
        check_shape_functions(tess)
    return tess


_SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------- tests

@settings(max_examples=250, **_SETTINGS)
@given(specs())
@example((3, "lattice", 0, 3, 1e-09, "qhull", None))  # a flat simplex in no group yet crashed the EDT
@example((2, "lattice", 2782, 7, 1e-09, "qhull", None))  # 4 collinear hull nodes merged
def test_tessellation_invariants(spec):
    run_spec(spec)


@settings(max_examples=60, **_SETTINGS)
@given(specs())
@example((2, "random", 121, 5, 0.0, "qhull", None))  # a 5-node polygon merged within delta: N >= -0.008
def test_shape_function_invariants(spec):
    run_spec(spec, shapes=True)


@pytest.mark.slow
@pytest.mark.parametrize("shapes", [False, True], ids=["tessellation", "shape_functions"])
@settings(max_examples=10000, **_SETTINGS)
@given(specs())
def test_invariants_10000(shapes, spec):
    run_spec(spec, shapes=shapes)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_of_cloud_once(dim, kind):
    """Each generator at its typical size, with the alpha-shape, shape functions included."""
    tess = run_spec((dim, kind, 7, 4 if dim == 2 else 3, 0.01 if kind == "lattice" else 0.0,
                     BACKENDS[-1] if dim == 2 else "qhull", None if kind == "slab" else 1.25),
                    shapes=True)
    assert tess.kept.any()


#: Failing examples found by the properties and fixed in the EDT (docs/edt.md §2, docs/reliability.md):
#: every check holds on them now.
FIXED = [
    ((2, "lattice", 0, 4, 1e-9, "qhull", None), "a quad merged within delta: Laplace "
     "shape functions from -3.9 to 7.4"),
    ((3, "lattice", 0, 3, 1e-12, "qhull", None), "a merged polyhedron whose surface "
     "triangles did not close: assembly raised ValueError"),
    ((3, "lattice", 1, 3, 1e-8, "qhull", None), "6-node polyhedra with shape functions "
     "down to -1.35"),
    ((3, "layer", 1, 4, 1e-12, "qhull", None), "the kept elements depended on the input order"),
    ((3, "lattice", 9, 4, 1e-8, "qhull", None), "5- and 6-node polyhedra (flat simplices joined "
     "to a hull-face sliver of radius 1e8 h) at jitter 1e-8 h: shape functions from -98 to 98, "
     "linear precision off by 130 h"),
    ((2, "clustered", 891, 7, 0.0, "qhull", None), "a quadrilateral with a 0.006 h edge merged "
     "within delta h of its circle: N down to -0.016 (the tolerance now scales with the "
     "shortest edge)"),
    ((3, "blobs", 0, 2, 0.0, "qhull", None), "two separate exact lattices with alpha=None: the "
     "cospherical slivers of the hull between them were elements of their own, which depended "
     "on the input order"),
    ((3, "blobs", 1792, 2, 1e-8, "qhull", None), "two hull-face slivers of radius 7e7 h grouped "
     "because their (nearly planar) spheres agreed: linear precision off by 1.4e-4 h (found by "
     "the slow run; a sliver's sphere must now be no larger than its longest edge to group)"),
    ((2, "clustered", 12413, 5, 0.0, "qhull", None), "a needle (0.065 h edge) joined a flat "
     "cap triangle of circumradius 5.6 h, its node 0.0059 h off the circle (e / l = 0.091): "
     "N down to -0.0375 (found by the slow run with a short-edge factor of 10; 3 now)"),
]


@pytest.mark.parametrize("spec,what", FIXED, ids=[w.split(":")[0][:40] for _, w in FIXED])
def test_fixed_failures_of_the_core(spec, what):
    assert run_spec(spec, shapes=True, order=True).kept.any()
