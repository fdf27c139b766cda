"""Laplace functions on merged near-cospherical polygons / polyhedra (issue 10, item 4).

Near-lattices merge into whole cells whose nodes are only nearly cospherical.
Measured here, on the elements' own quadrature points (the points the
assembly uses) and on their shared faces:

* linear completeness: ``Σ N_i = 1``, ``Σ N_i x_i = x``, ``Σ ∇N_i = 0``,
  ``Σ x_i ⊗ ∇N_i = I``;
* the lower bound ``N_i >= -C δ / h`` (measured: ``N_i >= 0``);
* conformity: the jump of every shape function across each face shared by two
  merged elements, evaluated from both sides at the face's quadrature points.
"""
import numpy as np
import pytest

from mfem_py import Assembler, Tessellation, laplace_shape, solve_dirichlet
from mfem_py.assembly import _map, _rule
from mfem_py.geometry import jitter, lattice

#: barycentric points of a Gauss rule on a segment (2-D faces) / triangle (3-D faces)
FACE_POINTS = {2: np.array([[0.5 - 0.5 / np.sqrt(3), 0.5 + 0.5 / np.sqrt(3)],
                            [0.5 + 0.5 / np.sqrt(3), 0.5 - 0.5 / np.sqrt(3)]]),
               3: np.array([[2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])}


def _cloud(dim, n, amp, seed=3):
    h = 1 / n
    p = lattice([0] * dim, [1] * dim, h)
    onb = np.any((p < 1e-12) | (p > 1 - 1e-12), axis=1)
    return jitter(p, h, amp, fixed=onb, seed=seed), h


def _values(t, e, x):
    nodes = t.points[t.element_nodes(e)]
    nodes = np.broadcast_to(nodes, (len(x),) + nodes.shape)
    if t.dim == 2:
        return laplace_shape(x, nodes)
    facets, owner = t.element_surface
    return laplace_shape(x, nodes, facets[owner == e])


@pytest.mark.parametrize("dim, n", [(2, 8), (3, 4)])
@pytest.mark.parametrize("amp", [1e-6, 1e-3, 3e-3, 0.25])
def test_completeness_and_lower_bound_at_quadrature_points(dim, n, amp):
    p, h = _cloud(dim, n, amp)
    t = Tessellation(p)
    if amp <= 3e-3:  # every lattice cell one element
        assert t.n_elements == n ** dim and np.all(t.element_size == 2 ** dim)
    cel, cv = t.polytope_cells
    X, W = _rule(dim, 4)
    x, _, _ = _map(cv, X, W)
    lows = []
    for e in np.unique(cel):
        xe = x[cel == e].reshape(-1, dim)
        N, dN = _values(t, e, xe)
        nodes = t.points[t.element_nodes(e)]
        assert np.abs(N.sum(axis=1) - 1).max() < 1e-14
        assert np.abs(N @ nodes - xe).max() < 1e-12 * h
        assert np.abs(dN.sum(axis=1)).max() < 1e-12 / h
        assert np.abs(np.einsum("id,qie->qde", nodes, dN) - np.eye(dim)).max() < 1e-11
        lows.append(N.min())
    assert min(lows) >= -t.delta  # the bound -C delta / h with C = 1 (measured: >= 0)


@pytest.mark.parametrize("dim, n", [(2, 8), (3, 4)])
@pytest.mark.parametrize("amp", [0.0, 1e-6, 1e-5, 1e-3, 1e-2, 0.25])
def test_shape_functions_are_conforming_across_shared_faces(dim, n, amp):
    """Both elements on a shared face give every shape function the same value at
    the face's quadrature points (measured jump: 1e-15 in 2-D, up to 5e-7 at 1e-7 h
    jitter in 3-D, 6e-11 at 1e-3 h)."""
    p, h = _cloud(dim, n, amp)
    t = Tessellation(p)
    facets, owner = t.element_surface
    glob = np.sort(t.element_node_index[t.element_ptr[owner][:, None] + facets], axis=1)
    _, inv = np.unique(glob, axis=0, return_inverse=True)
    inv = inv.ravel()
    order = np.argsort(inv, kind="stable")
    pair = order[:-1][inv[order[:-1]] == inv[order[1:]]]
    poly = t.element_size > dim + 1
    jumps = []
    for a in pair[:120]:  # (every face: 288 in 3-D at 4^3, 5 s)
        b = order[np.searchsorted(inv[order], inv[a]) + 1]
        ea, eb = owner[a], owner[b]
        if not (poly[ea] and poly[eb]):
            continue
        xf = FACE_POINTS[dim] @ t.points[glob[a]]
        full = []
        for e in (ea, eb):
            N, _ = _values(t, e, xf)
            f = np.zeros((len(xf), len(p)))
            f[:, t.element_nodes(e)] = N
            full.append(f)
        jumps.append(np.abs(full[0] - full[1]).max())
    assert amp == 0.25 or len(jumps) > 0
    if jumps:
        assert max(jumps) < (1e-13 if dim == 2 or amp == 0 else 1e-6)


@pytest.mark.parametrize("dim", [2])
def test_patch_test_on_merged_elements(dim):
    # a linear u is reproduced exactly by the assembled operator on a cloud with merged,
    # non-cocircular polygons (the gradient correction; 2-D only, see assembly)
    n = 8 if dim == 2 else 4
    p, h = _cloud(dim, n, 3e-3)
    t = Tessellation(p)
    assert t.n_merged == n ** dim
    onb = np.any((p < 1e-12) | (p > 1 - 1e-12), axis=1)
    u = 1 + p @ np.arange(1.0, dim + 1)
    K = Assembler(t).K()
    assert np.abs(K @ u)[~onb].max() < 1e-12 * abs(K).max()
    uh, _ = solve_dirichlet(K, np.zeros(len(p)), onb, u[onb], rtol=1e-14)
    assert np.abs(uh - u).max() < 1e-10
