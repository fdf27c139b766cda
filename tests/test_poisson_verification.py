"""Small version of verification/poisson_cube.py: rates and equalities (issue 2, item 7)."""
import numpy as np
import pytest

from _scripts import load

pc = load("verification/poisson_cube.py")


@pytest.fixture(scope="module")
def results():
    return pc.run({2: [8, 16, 32], 3: [6, 12]}, out=None)


def _rows(res, dim, kind):
    return [c for c in res["cases"] if c["dim"] == dim and c["kind"] == kind]


@pytest.mark.parametrize("dim", [2, 3])
def test_lattice_mfem_equals_q1(results, dim):
    for r in _rows(results, dim, "lattice"):
        # K and M are identical (tests/test_assembly.py, 1e-10); the load and the
        # error integrals use order-4 rules on the two/six sub-simplices vs
        # scikit-fem's tensor rule on the box, so the non-polynomial f gives
        # differences in the 4th digit: equal to 3 significant digits.
        assert r["mfem_l2"] == pytest.approx(r["q1_l2"], rel=1e-3)
        assert r["mfem_h1"] == pytest.approx(r["q1_h1"], rel=1e-3)
        assert r["mfem_centre"] == pytest.approx(r["q1_centre"], rel=1e-4)
        # Q1 beats the P1 split in L2 and overshoots the centre where P1 undershoots
        assert r["mfem_l2"] < r["p1_l2"]
        assert r["mfem_centre"] > 1 > r["p1_centre"]


@pytest.mark.parametrize("dim", [2, 3])
def test_general_position_mfem_equals_p1(results, dim):
    for r in _rows(results, dim, "random"):
        assert r["merged_elements"] == 0 and r["flat_simplices"] == 0
        assert r["mfem_l2"] == pytest.approx(r["p1_l2"], rel=1e-8)
        assert r["mfem_h1"] == pytest.approx(r["p1_h1"], rel=1e-8)


@pytest.mark.parametrize("dim, kind", [(2, "lattice"), (2, "jittered"), (3, "lattice"),
                                       (3, "jittered")])
def test_convergence_rates(results, dim, kind):
    r = _rows(results, dim, kind)[-1]
    assert r["mfem_l2_rate"] >= 1.9
    assert r["mfem_h1_rate"] >= 0.9


def test_jittered_close_to_p1(results):
    # groups within the merge tolerance of a sphere become polygons / polyhedra:
    # MFEM is not P1 there, and no less accurate (measured 0-12 % better)
    for dim in (2, 3):
        for r in _rows(results, dim, "jittered"):
            assert r["mfem_l2"] <= r["p1_l2"] * (1 + 1e-9)
            assert r["mfem_l2"] == pytest.approx(r["p1_l2"], rel=0.15)


def test_random_default_tolerance_no_worse_than_p1(results):
    # the main random columns use a tiny tolerance (plain Delaunay, = P1); the default
    # one merges the groups within 1e-2 h of a sphere (less next to short edges) and is
    # no less accurate
    for dim in (2, 3):
        rows = _rows(results, dim, "random")
        assert rows[-1]["default_delta_merged"] > 0
        for r in rows:
            assert r["default_delta_l2"] <= r["p1_l2"] * (1 + 1e-3)


@pytest.mark.slow
def test_full_verification_rates():
    res = pc.run(pc.FULL, out=None, plot=False)
    for dim in (2, 3):
        for kind in ("lattice", "jittered"):
            r = _rows(res, dim, kind)[-1]
            assert r["mfem_l2_rate"] >= 1.9 and r["mfem_h1_rate"] >= 0.9
    assert _rows(res, 3, "lattice")[-1]["nodes"] >= 100_000
