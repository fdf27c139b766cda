"""Dirichlet condensation and AMG-preconditioned CG."""
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from mfem_py import Assembler, Tessellation, solve_dirichlet, solve_poisson
from mfem_py.geometry import lattice


@pytest.fixture(scope="module")
def system():
    rng = np.random.default_rng(6173)
    p = rng.random((1500, 2))
    tess = Tessellation(p)
    A = Assembler(tess)
    return tess, A.K(), A.load(lambda x: np.ones(len(x)))


@pytest.mark.parametrize("method", ["rs", "sa"])
def test_condensed_solve_matches_direct(system, method):
    tess, K, b = system
    D = tess.boundary_nodes
    vals = np.sin(tess.points[D, 0])
    x, info = solve_dirichlet(K, b, D, vals, method=method, rtol=1e-12)
    I = np.setdiff1d(np.arange(len(b)), D)
    xd = np.zeros(len(b))
    xd[D] = vals
    xd[I] = spsolve(K[I][:, I].tocsc(), b[I] - K[I][:, D] @ vals)
    assert info.converged and info.residual < 1e-12
    assert np.abs(x - xd).max() < 1e-9 * np.abs(xd).max()
    assert np.all(x[D] == vals)
    assert info.n_unknowns == I.size and info.method == method


def test_condensed_system_is_symmetric(system):
    tess, K, b = system
    D = tess.boundary_nodes
    I = np.setdiff1d(np.arange(len(b)), D)
    KII = K[I][:, I]
    assert abs(KII - KII.T).max() < 1e-14 * abs(KII).max()


def test_warm_start_needs_fewer_iterations(system):
    tess, K, b = system
    D = tess.boundary_nodes
    x, info = solve_dirichlet(K, b, D, rtol=1e-10)
    x2, info2 = solve_dirichlet(K, b, D, rtol=1e-10, x0=x * (1 + 1e-6))
    assert info2.iterations < info.iterations


def test_empty_rows_fixed_at_zero():
    K = sp.diags([2.0, 0.0, 2.0])
    x, info = solve_dirichlet(K, np.array([2.0, 0.0, 4.0]))
    assert np.allclose(x, [1.0, 0.0, 2.0])


@pytest.mark.parametrize("kw, match", [
    ({"dirichlet": [0, 10**6]}, "out of range"),
    ({"dirichlet": [-1]}, "out of range"),
    ({"dirichlet": [0, 1], "values": np.ones(5)}, "Dirichlet values"),
    ({"method": "ilu"}, "unknown AMG"),
])
def test_bad_solver_input(system, kw, match):
    tess, K, b = system
    with pytest.raises(ValueError, match=match):
        solve_dirichlet(K, b, **kw)


def test_nan_rhs_rejected(system):
    tess, K, b = system
    b = b.copy()
    b[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        solve_dirichlet(K, b, tess.boundary_nodes)


def test_solve_poisson_dirichlet_out_of_range():
    p = lattice([0, 0], [1, 1], 0.25)
    with pytest.raises(ValueError, match="out of range"):
        solve_poisson(p, lambda x: np.ones(len(x)), [0, 1000])


def test_solve_poisson_reproduces_linear_solution():
    # Linear u is reproduced exactly by MFEM (linear completeness) on a jittered cloud.
    rng = np.random.default_rng(27182)
    h = 0.1
    p = lattice([0, 0], [1, 1], h)
    onb = np.any((p < 1e-12) | (p > 1 - 1e-12), axis=1)
    p[~onb] += rng.uniform(-0.25 * h, 0.25 * h, (np.sum(~onb), 2))
    u_ex = 1 + 2 * p[:, 0] - 3 * p[:, 1]
    res = solve_poisson(p, lambda x: np.zeros(len(x)), onb, u_ex[onb], rtol=1e-13)
    assert np.abs(res.u - u_ex).max() < 1e-10


def test_one_setup_serves_several_right_hand_sides(system):
    from mfem_py.solvers import AMGCG, Condensation
    tess, K, b = system
    cond = Condensation(K, tess.boundary_nodes)
    solver = AMGCG("rs", rtol=1e-12).setup(cond.matrix)
    x1, i1 = solver.solve(cond.rhs(b))
    x2, i2 = solver.solve(cond.rhs(2 * b))
    ref, _ = solve_dirichlet(K, 2 * b, tess.boundary_nodes, rtol=1e-12)
    assert i1.converged and i2.converged
    assert np.abs(cond.expand(x2) - ref).max() < 1e-9 * np.abs(ref).max()
    assert np.abs(x2 - 2 * x1).max() < 1e-9 * np.abs(x2).max()


@pytest.mark.parametrize("spec", ["direct", ("amg", {"amg": "sa", "rtol": 1e-12}),
                                  ("amg", {"amg": "two-level", "smoothing": "split",
                                           "rtol": 1e-12})])
def test_solver_strategies_agree_with_a_direct_solve(system, spec):
    tess, K, b = system
    D = tess.boundary_nodes
    vals = np.cos(tess.points[D, 1])
    x, info = solve_dirichlet(K, b, D, vals, solver=spec)
    I = np.setdiff1d(np.arange(len(b)), D)
    xd = np.zeros(len(b))
    xd[D] = vals
    xd[I] = spsolve(K[I][:, I].tocsc(), b[I] - K[I][:, D] @ vals)
    assert info.converged and info.residual < 1e-11
    assert np.abs(x - xd).max() < 1e-9 * np.abs(xd).max()


def test_condensation_with_a_cheaper_preconditioner_matrix(system):
    """The preconditioner may come from a spectrally equivalent matrix (K for K + cS)."""
    from mfem_py.solvers import AMGCG, Condensation
    tess, K, b = system
    cond = Condensation(2.0 * K, tess.boundary_nodes)
    x, info = AMGCG("two-level", rtol=1e-12).setup(cond.matrix, cond.condense(K)).solve(
        cond.rhs(b))
    ref, _ = solve_dirichlet(K, 0.5 * b, tess.boundary_nodes, rtol=1e-12)
    assert info.converged
    assert np.abs(cond.expand(x) - ref).max() < 1e-9 * np.abs(ref).max()


def test_bad_solver_strategy_is_named():
    from mfem_py.solvers import AMGCG, linear_solver
    with pytest.raises(ValueError, match="unknown linear solver 'petsc'"):
        linear_solver("petsc")
    with pytest.raises(ValueError, match="unknown AMG method"):
        AMGCG("gmg")
    with pytest.raises(ValueError, match="rtol"):
        AMGCG(rtol=0.0)


@pytest.mark.parametrize("method", ["rs", "sa"])
def test_lean_vcycle_is_pyamgs_vcycle(method):
    import pyamg
    from mfem_py.solvers import _VCycle, amg_solver
    rng = np.random.default_rng(2)
    A = pyamg.gallery.poisson((60, 60), format="csr")
    ml = amg_solver(A, method, {"max_coarse": 300, "coarse_solver": "splu"})
    assert len(ml.levels) >= 3
    b = rng.random(A.shape[0])
    ref = ml.aspreconditioner() @ b
    assert np.abs(_VCycle(ml)(b) - ref).max() <= 1e-13 * np.abs(ref).max()


def test_default_pressure_solvers_match_direct(system):
    from mfem_py.solvers import Condensation, default_pressure_solver
    tess, K, b = system
    D = tess.boundary_nodes
    I = np.setdiff1d(np.arange(len(b)), D)
    A = K + 0.5 * sp.diags(np.r_[np.ones(len(b) // 2), np.zeros(len(b) - len(b) // 2)]) @ K
    A = sp.csr_matrix(0.5 * (A + A.T))  # SPD, spectrally equivalent to K, more work per row
    ref = np.zeros(len(b))
    ref[I] = spsolve(A[I][:, I].tocsc(), b[I])
    cond = Condensation(A, D)
    for dim in (2, 3):
        for P in (None, cond.condense(K)):
            solver = default_pressure_solver(dim, rtol=1e-12).setup(cond.matrix, P)
            x, info = solver.solve(cond.rhs(b))
            x = cond.expand(x)
            assert info.converged and np.abs(x - ref).max() <= 1e-9 * np.abs(ref).max()


def test_pcg_is_scipys_cg():
    """Same algorithm and stopping test as scipy's cg: same iterations, same answer."""
    import pyamg
    from scipy.sparse.linalg import cg
    from mfem_py.solvers import _VCycle, amg_solver, pcg
    rng = np.random.default_rng(4)
    A = pyamg.gallery.poisson((50, 50), format="csr")
    b = rng.random(A.shape[0])
    x0 = rng.random(A.shape[0])
    M = _VCycle(amg_solver(A, "sa", {"smooth": None, "max_levels": 2, "coarse_solver": "splu"}))
    count = [0]
    ref, flag = cg(A, b, x0=x0, rtol=1e-9, M=sp.linalg.LinearOperator(A.shape, matvec=M),
                   callback=lambda _: count.__setitem__(0, count[0] + 1))
    x0_copy = x0.copy()
    x, its, ok = pcg(A, b, x0=x0, M=M, rtol=1e-9)
    assert flag == 0 and ok and its == count[0] > 5
    assert np.array_equal(x0, x0_copy)  # the guess is not overwritten
    assert np.linalg.norm(b - A @ x) < 1e-9 * np.linalg.norm(b)
    assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()
    # unpreconditioned, and a budget too small to converge
    x, its, ok = pcg(A, b, rtol=1e-9, maxiter=3)
    assert its == 3 and not ok


def test_split_smoothing_vcycle_is_a_symmetric_positive_preconditioner():
    import pyamg
    from mfem_py.solvers import _VCycle, amg_solver, pcg
    rng = np.random.default_rng(6)
    A = pyamg.gallery.poisson((40, 40), format="csr")
    ml = amg_solver(A, "sa", {"smooth": None, "max_levels": 2, "coarse_solver": "splu"})
    M = _VCycle(ml, "split")
    x, y = rng.random((2, A.shape[0]))
    # symmetric (forward sweep before, backward after) and positive
    assert x @ M(y) == pytest.approx(y @ M(x), rel=1e-12)
    assert x @ M(x) > 0 and y @ M(y) > 0
    # it differs from PyAMG's symmetric pairs, and CG converges with it
    assert np.abs(M(x) - _VCycle(ml)(x)).max() > 1e-6 * np.abs(M(x)).max()
    b = rng.random(A.shape[0])
    sol, its, ok = pcg(A, b, M=M, rtol=1e-10)
    assert ok and np.linalg.norm(b - A @ sol) < 1e-10 * np.linalg.norm(b)
    with pytest.raises(ValueError, match="smoothing"):
        _VCycle(ml, "jacobi")


@pytest.mark.parametrize("smoothing", ["symmetric", "split"])
def test_lean_two_level_aggregation_is_pyamgs_hierarchy(smoothing, system):
    from mfem_py.solvers import _TWO_LEVEL_UA, _VCycle, _two_level_aggregation, amg_solver
    tess, K, b = system
    D = tess.boundary_nodes
    I = np.setdiff1d(np.arange(len(b)), D)
    A = sp.csr_matrix(K)[I][:, I]
    ml = amg_solver(A, "sa", _TWO_LEVEL_UA)
    ref = _VCycle(ml, smoothing)
    lean = _two_level_aggregation(A, smoothing)
    assert lean.A[1].shape == ml.levels[1].A.shape and len(ml.levels) == 2
    x = np.random.default_rng(5).random(A.shape[0])
    assert np.abs(lean(x) - ref(x)).max() <= 1e-11 * np.abs(ref(x)).max()
    # too small for two levels: no lean hierarchy (solve_dirichlet uses PyAMG's)
    assert _two_level_aggregation(sp.identity(8, format="csr")) is None


def test_principal_submatrix_is_fancy_indexing(system):
    from mfem_py.solvers import _principal_submatrix
    _, K, b = system
    keep = np.random.default_rng(2).random(len(b)) < 0.7
    sub = _principal_submatrix(sp.csr_matrix(K), keep)
    ref = sp.csr_matrix(K)[keep][:, keep]
    assert sub.shape == ref.shape and sub.has_sorted_indices
    assert abs(sub - ref).max() == 0.0 and sub.nnz == ref.nnz


def test_nonzero_dirichlet_values_enter_the_right_hand_side(system):
    tess, K, b = system
    D = tess.boundary_nodes
    g = 1.0 + tess.points[D, 0]
    x, info = solve_dirichlet(K, b, D, g, rtol=1e-12)
    assert info.converged and np.allclose(x[D], g)
    # against a direct solve of the condensed system K_II x_I = b_I - K_ID g
    from scipy.sparse.linalg import spsolve
    I = np.setdiff1d(np.arange(len(b)), D)
    Kc = sp.csr_matrix(K)
    ref = spsolve(sp.csc_matrix(Kc[I][:, I]), b[I] - Kc[I][:, D] @ g)
    assert np.abs(x[I] - ref).max() < 1e-9 * np.abs(ref).max()
    assert np.abs(ref).max() > 0.5  # the boundary values matter
