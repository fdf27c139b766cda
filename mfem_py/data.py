"""Experimental reference data for the verification.

The CSV files ship once, inside the package (``mfem_py/reference_data/``,
read via :mod:`importlib.resources`), each with the comment lines that give
its source and units; ``mfem_py/reference_data/README.md`` lists them.

Dimensionless variables (column of width ``a`` and height ``n^2 a``, here
``n^2 = 2``):

* surge front ``Z = x_front / a`` against ``T = t sqrt(n^2 g / a)``;
* residual height ``H = h / (n^2 a)`` against ``tau = t sqrt(g / a)``.

Sources: Martin & Moyce (1952), Phil. Trans. R. Soc. A 244:312-324 (Tables 2
and 6, Figure 3); Koshizuka & Oka (1996), Nucl. Sci. Eng. 123:421-434;
Lobovský et al. (2014), J. Fluids Struct. 48:407-434 (H = 0.3 m column 0.6 m
long in a 1.61 m tank: wall pressure at sensor 1, water levels H1 and H3,
``T = t sqrt(g/H)``).

>>> T, Z = load_martin_moyce_front()
>>> float(T[0]), float(Z[0])
(0.0, 1.0)
"""
from __future__ import annotations

import logging
from importlib import resources

from .io import read_csv

logger = logging.getLogger(__name__)

__all__ = [
    "REFERENCE_FILES",
    "reference_files",
    "read_reference",
    "load_martin_moyce_front",
    "load_martin_moyce_height",
    "load_koshizuka_oka_front",
    "load_lobovsky_pressure",
    "load_lobovsky_level",
]

#: Shipped reference files, by short key.
REFERENCE_FILES = {
    "martin_moyce_table2_front": "martin_moyce_1952_n2_2_a2.25in_table2_front.csv",
    "martin_moyce_table6_height": "martin_moyce_1952_n2_2_a2.25in_table6_height.csv",
    "martin_moyce_fig3_a2.25in": "martin_moyce_1952_n2_2_a2.25in_fig3.csv",
    "martin_moyce_fig3_a1.125in": "martin_moyce_1952_n2_2_a1.125in_fig3.csv",
    "koshizuka_oka_front": "koshizuka_oka_1996_front.csv",
    "lobovsky_pressure_sensor1": "lobovsky_2014_h300_pressure_sensor1.csv",
    "lobovsky_level_h1": "lobovsky_2014_h300_water_level_h1.csv",
    "lobovsky_level_h3": "lobovsky_2014_h300_water_level_h3.csv",
}

_PACKAGE_DIR = "reference_data"


def reference_files():
    """Names of the CSV files shipped in ``mfem_py/reference_data``."""
    root = resources.files("mfem_py") / _PACKAGE_DIR
    return sorted(p.name for p in root.iterdir() if p.name.endswith(".csv"))


def _text(filename):
    return (resources.files("mfem_py") / _PACKAGE_DIR / filename).read_text(encoding="utf-8")


def read_reference(name):
    """Read one shipped reference file.

    Parameters
    ----------
    name : str
        A key of :data:`REFERENCE_FILES` or a file name in
        ``mfem_py/reference_data``.

    Returns
    -------
    columns : dict of str -> ndarray
        The columns by header name (floats).
    comments : list of str
        The leading ``#`` comment lines (source, units), without the ``#``.
    """
    filename = REFERENCE_FILES.get(name, name)
    try:
        text = _text(filename)
    except FileNotFoundError:
        raise ValueError(f"unknown reference data {name!r}; known: {sorted(REFERENCE_FILES)}") from None
    comments = [ln.lstrip()[1:].strip() for ln in text.splitlines() if ln.lstrip().startswith("#")]
    return read_csv(text), comments


def _normalize_a(a):
    s = str(a).strip().lower().replace(" ", "").removesuffix("in").removesuffix("inch")
    try:
        val = float(s)
    except ValueError:
        raise ValueError(f"column width a={a!r}: use '2.25in' or '1.125in'") from None
    for known in ("2.25", "1.125"):
        if abs(val - float(known)) < 1e-9:
            return known
    raise ValueError(f"Martin & Moyce data exist for a = 2.25 in and 1.125 in, not {a!r}")


def load_martin_moyce_front(a="2.25in", source="table"):
    """Martin & Moyce (1952) surge front, ``n^2 = 2``.

    Parameters
    ----------
    a : str or float
        Column width, ``"2.25in"`` (default) or ``"1.125in"`` (numbers are
        read as inches).
    source : {"table", "figure"}
        ``"table"``: Table 2 (tabulated, only for a = 2.25 in; starts at
        ``T = 0, Z = 1``). ``"figure"``: digitized from Figure 3.

    Returns
    -------
    T : ndarray
        ``t sqrt(2 g / a)``.
    Z : ndarray
        ``x_front / a``.
    """
    key = _normalize_a(a)
    if source == "table":
        if key != "2.25":
            raise ValueError("Table 2 is for a = 2.25 in; use source='figure' for a = 1.125 in")
        cols, _ = read_reference("martin_moyce_table2_front")
    elif source == "figure":
        cols, _ = read_reference(f"martin_moyce_fig3_a{key}in")
    else:
        raise ValueError(f"source must be 'table' or 'figure', got {source!r}")
    return cols["T"], cols["Z"]


def load_martin_moyce_height():
    """Martin & Moyce (1952) Table 6: residual column height at the left wall.

    Returns
    -------
    tau : ndarray
        ``t sqrt(g / a)``.
    H : ndarray
        ``h / (n^2 a)`` with ``n^2 = 2``.
    """
    cols, _ = read_reference("martin_moyce_table6_height")
    return cols["tau"], cols["H"]


def load_koshizuka_oka_front():
    """Koshizuka & Oka (1996) experimental surge front.

    Geometry: column ``L = 0.146 m`` wide, ``2L`` high, tank ``4L`` wide.

    Returns
    -------
    T : ndarray
        ``t sqrt(2 g / L)``.
    Z : ndarray
        ``x_front / L``.
    """
    cols, _ = read_reference("koshizuka_oka_front")
    return cols["T"], cols["Z"]



def load_lobovsky_pressure():
    """Lobovský et al. (2014) pressure at sensor 1 (far wall, about 3 mm above the floor).

    Returns
    -------
    T : ndarray
        ``t sqrt(g / H)``, ``H = 0.3 m``.
    P : ndarray
        ``p / (ρ g H)`` (block means of the original samples).
    P_max : ndarray
        Block maxima (the peaks).
    """
    cols, _ = read_reference("lobovsky_pressure_sensor1")
    return cols["T"], cols["P"], cols["P_max"]


def load_lobovsky_level(gauge):
    """Lobovský et al. (2014) water level at gauge ``"H1"`` (x = 0.300 m) or ``"H3"`` (x = 1.114 m).

    Returns
    -------
    T : ndarray
        ``t sqrt(g / H)``.
    W : ndarray
        Water level over ``H = 0.3 m``.
    """
    key = str(gauge).lower()
    if key not in ("h1", "h3"):
        raise ValueError(f"Lobovsky water-level gauges are 'H1' and 'H3', not {gauge!r}")
    cols, _ = read_reference(f"lobovsky_level_{key}")
    return cols["T"], cols["W"]
