"""Tests for mfem_py.data: shipped reference CSVs load and match the files."""
from pathlib import Path

import numpy as np
import pytest

from mfem_py import data
from mfem_py.io import read_csv

ROOT = Path(__file__).resolve().parents[1]


def test_martin_moyce_front_table2():
    T, Z = data.load_martin_moyce_front()
    assert T.shape == Z.shape == (16,)
    np.testing.assert_array_equal(T[:3], [0.00, 0.41, 0.84])
    np.testing.assert_array_equal(Z[:3], [1.00, 1.11, 1.22])
    assert T[-1] == 3.33 and Z[-1] == 4.11
    assert np.all(np.diff(T) > 0) and np.all(np.diff(Z) > 0)
    T2, Z2 = data.load_martin_moyce_front(a=2.25)
    np.testing.assert_array_equal(T, T2)


def test_martin_moyce_front_figure():
    T, Z = data.load_martin_moyce_front("1.125in", source="figure")
    np.testing.assert_array_equal([T[0], Z[0]], [0.849, 1.245])
    T, Z = data.load_martin_moyce_front("2.25 in", source="figure")
    np.testing.assert_array_equal([T[0], Z[0]], [0.832, 1.217])
    assert len(T) == 15
    with pytest.raises(ValueError):
        data.load_martin_moyce_front("1.125in")  # no table for the small column
    with pytest.raises(ValueError):
        data.load_martin_moyce_front("3in")
    with pytest.raises(ValueError):
        data.load_martin_moyce_front(source="photo")


def test_martin_moyce_height_table6():
    tau, H = data.load_martin_moyce_height()
    assert tau.shape == H.shape == (17,)
    np.testing.assert_array_equal(tau[:3], [0.00, 0.56, 0.77])
    np.testing.assert_array_equal(H[:3], [1.00, 0.94, 0.89])
    assert np.all(np.diff(H) < 0)


def test_koshizuka_oka_front():
    T, Z = data.load_koshizuka_oka_front()
    np.testing.assert_array_equal(T[:3], [0.000, 0.381, 0.769])
    np.testing.assert_array_equal(Z[:3], [1.000, 1.111, 1.252])
    assert len(T) == 9


def test_comments_and_unknown():
    cols, comments = data.read_reference("koshizuka_oka_front")
    assert comments[0].startswith("Koshizuka & Oka (1996)")
    assert set(cols) == {"T", "Z"}
    with pytest.raises(ValueError):
        data.read_reference("no_such_file.csv")


def test_shipped_files_carry_their_source_and_parse():
    names = data.reference_files()
    assert set(names) == set(data.REFERENCE_FILES.values())
    for name in names:
        shipped = (ROOT / "mfem_py" / "reference_data" / name).read_text()
        assert shipped.startswith("# ")  # comment header kept
        cols = read_csv(ROOT / "mfem_py" / "reference_data" / name)
        assert all(np.isfinite(c).all() for c in cols.values())


def test_lobovsky_data():
    T, P, Pmax = data.load_lobovsky_pressure()
    assert np.all(np.diff(T) > 0) and np.all(Pmax >= P - 1e-12)
    # the first impact on the far wall: p > 0.5 rho g H first at T = 2.4-2.5
    assert 2.3 < T[np.argmax(P > 0.5)] < 2.6
    for g in ("H1", "h3"):
        T, W = data.load_lobovsky_level(g)
        assert W[0] == pytest.approx(1.0 if g == "H1" else 0.0, abs=0.02)
    with pytest.raises(ValueError, match="H1"):
        data.load_lobovsky_level("H2")

