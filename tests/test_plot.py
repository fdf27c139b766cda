"""Tests for mfem_py.plot: files are written atomically and are valid PNG/GIF."""
import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.image as mpimg  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from PIL import Image  # noqa: E402

from mfem_py.cases import dam_break_state  # noqa: E402
from mfem_py.plot import make_gif, plot_front_comparison, plot_snapshot  # noqa: E402


def _state(h=0.146 / 6):
    s, _ = dam_break_state(h)
    pts, wall = s.x, s.is_wall
    p = 1000.0 * 9.81 * (0.292 - pts[:, 1])
    return pts, p, ~wall


def test_snapshot_png(tmp_path):
    pts, p, fluid = _state()
    fl = np.flatnonzero(fluid)
    edges = np.c_[fl[:-1], fl[1:]][:5]
    out = plot_snapshot(tmp_path / "snap.png", pts, p, fluid, boundary_edges=edges,
                        tank=(0.0, 0.584, 0.0, 0.292), t=0.05, figsize=(4, 3), dpi=50)
    assert out == tmp_path / "snap.png" and out.exists()
    img = mpimg.imread(out)
    assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50
    assert [f for f in os.listdir(tmp_path) if ".tmp" in f] == []


def test_snapshot_into_axes_and_3d():
    pts, p, fluid = _state()
    fig = Figure()
    ax = fig.add_subplot()
    assert plot_snapshot(ax, pts, p, fluid, title="x") is ax
    assert ax.get_title() == "x"
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
    p3 = np.c_[pts[:, 0], np.zeros(len(pts)), pts[:, 1]]
    ax3 = plot_snapshot(None, p3, None, fluid)
    assert ax3.get_ylabel() == "z (m)"
    with pytest.raises(ValueError):
        plot_snapshot(None, pts, p[:-1], fluid)


def test_gif_from_pngs_and_arrays(tmp_path):
    pts, p, fluid = _state()
    pngs = [plot_snapshot(tmp_path / f"f{k}.png", pts + [0.02 * k, 0.0], p, fluid,
                          figsize=(3, 2), dpi=40) for k in range(3)]
    gif = make_gif(pngs, tmp_path / "anim.gif", fps=5)
    with Image.open(pngs[0]) as first:
        size = first.size
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == 3
        assert im.size == size
        assert im.info["duration"] == 200
    arrays = [np.full((20, 30, 3), k * 60, np.uint8) for k in range(4)]
    arrays.append(np.zeros((10, 10, 3)))  # different size and float: resized
    with Image.open(make_gif(arrays, tmp_path / "b.gif", fps=10)) as im:
        assert im.n_frames == 5 and im.size == (30, 20)
    with pytest.raises(ValueError):
        make_gif([], tmp_path / "c.gif")


def test_front_comparison(tmp_path):
    T = np.linspace(0.0, 3.0, 20)
    out = plot_front_comparison(tmp_path / "front.png", {"MFEM h=a/20": (T, 1 + 0.9 * T)},
                                figsize=(4, 3), dpi=50)
    assert mpimg.imread(out).shape[2] in (3, 4)
    fig = Figure()
    ax = fig.add_subplot()
    plot_front_comparison(ax, {"sim": (T, 1 - 0.2 * T)}, kind="height")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["Martin & Moyce (1952), Table 6", "sim"]
    assert "tau" in ax.get_xlabel() and "H" in ax.get_ylabel()
    lines = ax.get_lines()
    assert lines[0].get_linestyle() == "None" and lines[0].get_marker() == "o"
    assert lines[1].get_linestyle() == "-"
    ax2 = Figure().add_subplot()
    plot_front_comparison(ax2, {"sim": (T, T)}, reference={})
    assert len(ax2.get_lines()) == 1 and "Z" in ax2.get_ylabel()
    with pytest.raises(ValueError):
        plot_front_comparison(ax2, {}, kind="speed")
