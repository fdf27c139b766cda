"""Tests for mfem_py.diagnostics on constructed clouds (exact numbers)."""
import numpy as np
import pytest

from mfem_py.diagnostics import (dimensionless_front, dimensionless_height, fluid_body,
                                 fluid_components, front_position, kinetic_energy,
                                 potential_energy, probe_values, residual_height)
from mfem_py.cases import dam_break_state
from mfem_py.geometry import lattice

H = 0.125  # binary fraction: lattice coordinates are exact


def _block():
    """Fluid block [H, 0.5] x [H, 1.0] at spacing H (48 nodes)."""
    return lattice([H, H], [0.5, 1.0], H)


def test_block_front_and_height():
    pts = _block()
    assert front_position(pts, None, H) == 0.5
    assert residual_height(pts, None, H) == 1.0


def test_detached_droplet_is_ignored():
    block = _block()
    droplet = np.array([[1.0, 0.25], [1.0 + H, 0.25], [1.0, 0.25 + H]])
    pts = np.vstack([block, droplet])
    assert front_position(pts, None, H) == 0.5
    assert front_position(pts, None, H, body="wall") == 0.5
    n, labels = fluid_components(pts, H)
    assert n == 2
    body = fluid_body(pts, None, H)
    assert body.sum() == len(block) and not body[len(block):].any()


def test_connect_distance():
    block = _block()
    near = np.vstack([block, [[0.5 + 1.4 * H, 1.0]]])   # within 1.5 h: part of the body
    far = np.vstack([block, [[0.5 + 1.6 * H, 1.0]]])    # beyond 1.5 h: a droplet
    assert front_position(near, None, H) == 0.5 + 1.4 * H
    assert front_position(far, None, H) == 0.5
    assert front_position(far, None, H, connect=2.0) == 0.5 + 1.6 * H
    # a diagonal neighbour (sqrt(2) h) is connected
    diag = np.vstack([block, [[0.5 + H, 1.0 + H]]])
    assert front_position(diag, None, H) == 0.5 + H


def test_walls_do_not_connect_fluid():
    block = _block()
    floor = np.c_[H * np.arange(0, 17), np.zeros(17)]          # wall nodes y = 0, x in [0, 2]
    droplet = np.array([[1.5, H], [1.5 + H, H]])                # sits on the floor
    pts = np.vstack([block, floor, droplet])
    fluid = np.r_[np.ones(len(block), bool), np.zeros(len(floor), bool), np.ones(2, bool)]
    assert front_position(pts, fluid, H) == 0.5
    # treating everything as fluid connects the droplet through the floor
    assert front_position(pts, None, H) == 2.0


def test_largest_versus_wall_body():
    small = lattice([H, H], [0.25, 0.25], H)              # 4 nodes at the wall
    big = lattice([1.0, H], [1.5, 0.5], H)                # 20 nodes, detached, further right
    pts = np.vstack([small, big])
    assert front_position(pts, None, H) == 1.5
    assert front_position(pts, None, H, body="wall") == 0.25
    with pytest.raises(ValueError):
        front_position(pts, None, H, body="biggest")


def test_no_fluid_gives_nan():
    pts = _block()
    assert np.isnan(front_position(pts, np.zeros(len(pts), bool), H))
    assert np.isnan(residual_height(pts, np.zeros(len(pts), bool), H))


def test_residual_height_band():
    block = _block()
    pts = np.vstack([block, [[0.99 * H, 1.5], [1.01 * H, 2.0]]])
    assert residual_height(pts, None, H) == 1.5       # x = 1.01 h is outside the band
    assert residual_height(pts, None, H, band=1.1) == 2.0
    assert residual_height(pts, None, H, floor=0.5) == 1.0
    assert residual_height(pts, None, H, wall_x=0.375) == 2.0
    fluid = np.ones(len(pts), bool)
    fluid[-2] = False
    assert residual_height(pts, fluid, H) == 1.0


def test_dam_break_initial_state():
    a = 0.146
    s, _ = dam_break_state(a / 10)
    pts, wall = s.x, s.is_wall
    x = front_position(pts, ~wall, a / 10)
    assert x == pytest.approx(a, abs=1e-12)
    assert residual_height(pts, ~wall, a / 10) == pytest.approx(2 * a, abs=1e-12)
    T, Z = dimensionless_front(0.0, x, a)
    assert T == 0.0 and Z == pytest.approx(1.0)
    tau, Hd = dimensionless_height(1.0, 2 * a, a, g=9.81)
    assert tau == pytest.approx(np.sqrt(9.81 / a)) and Hd == pytest.approx(1.0)
    T, _ = dimensionless_front(np.array([1.0]), np.array([a]), a)
    assert T[0] == pytest.approx(np.sqrt(2 * 9.81 / a))


def test_probe_values():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]])
    vals = np.array([1.0, 3.0, 5.0, 100.0])
    probes = np.array([[0.5, 0.0], [0.0, 0.0], [10.0, 10.0], [0.25, 0.25]])
    out, count = probe_values(pts, vals, probes, radius=1.0, return_count=True)
    assert out[0] == 2.0                        # two nodes at equal distance
    assert out[1] == 1.0                        # only the node on the probe (others at q = 1)
    assert out[2] == 0.0                        # no node: fill_value
    assert list(count) == [2, 1, 0, 3]
    d = np.sqrt([0.125, 0.625, 0.625])
    w = (1 - d) ** 4 * (1 + 4 * d)
    assert out[3] == pytest.approx(np.dot(w, vals[:3]) / w.sum(), rel=1e-14)
    out = probe_values(pts, vals, probes, radius=1.0, weights="uniform", nan_if_empty=True)
    assert out[3] == 3.0 and np.isnan(out[2])
    assert probe_values(pts, vals, probes[2], radius=1.0, fill_value=-1.0) == -1.0
    vec = probe_values(pts, np.c_[vals, 2 * vals], probes[:1], radius=1.0)
    np.testing.assert_array_equal(vec, [[2.0, 4.0]])
    assert np.isfinite(probe_values(pts, vals, probes, radius=0.1)).all()


def test_energies():
    v = np.array([[1.0, 0.0], [0.0, 2.0], [3.0, 4.0]])
    assert kinetic_energy(2.0, v) == 0.5 * 2.0 * (1 + 4 + 25)
    assert kinetic_energy(np.array([1.0, 2.0, 3.0]), v) == 0.5 * (1 + 8 + 75)
    y = np.array([0.0, 1.0, 2.0])
    assert potential_energy(np.array([1.0, 2.0, 3.0]), y, g=10.0) == 10.0 * (2 + 6)
    assert potential_energy(1.0, y, g=10.0, reference=1.0) == 0.0
    with pytest.raises(ValueError):
        potential_energy(1.0, v)


# ----------------------------------------------------------------------------- progress
# (mfem_py.progress is tested here: a progress line is a run diagnostic)

import io  # noqa: E402
import logging  # noqa: E402

from mfem_py.progress import Progress, format_duration  # noqa: E402


class _Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class _TTY(io.StringIO):
    def isatty(self):
        return True


def test_format_duration():
    assert format_duration(0) == "0:00:00"
    assert format_duration(3725.4) == "1:02:05"
    assert format_duration(float("inf")) == "--:--:--"
    assert format_duration(None) == "--:--:--"


def test_progress_lines_and_rate_limit():
    out, clock = io.StringIO(), _Clock()
    prog = Progress(total_time=2.0, every_seconds=1.0, stream=out, clock=clock)
    line = prog.update(0, 0.0, 1e-3, 1200, 0.0)
    assert line == ("step      0  t=0.00000 s (0.0%)  dt=1.000e-03 s  nodes=1200  dV=+0.000%  "
                    "elapsed 0:00:00  remaining --:--:--")
    clock.now += 0.5
    assert prog.update(1, 0.001, 1e-3, 1200, 1e-4) is None          # rate-limited
    clock.now += 9.5                                                 # 10 s for 0.5 s simulated
    line = prog.update(500, 0.5, 1e-3, 1201, -0.0123, cg_iters=12, res=1.5e-9)
    assert line == ("step    500  t=0.50000 s (25.0%)  dt=1.000e-03 s  nodes=1201  dV=-1.230%  "
                    "elapsed 0:00:10  remaining 0:00:30  cg_iters=12  res=1.5e-09")
    assert out.getvalue().count("\n") == 2 and "\r" not in out.getvalue()
    clock.now += 0.1
    assert prog.update(501, 0.501, 1e-3, 1201, None) is None
    prog.close()                                                     # prints the last state
    last = out.getvalue().splitlines()[-1]
    assert last.startswith("step    501") and "dV=n/a" in last
    assert out.getvalue().endswith("\n")


def test_progress_tty_uses_carriage_return(caplog):
    out, clock = _TTY(), _Clock()
    with caplog.at_level(logging.DEBUG, logger="mfem_py.progress"):
        with Progress(1.0, every_seconds=0.0, stream=out, clock=clock) as prog:
            prog.update(0, 0.0, 0.01, 10, 0.0)
            clock.now += 1.0
            prog.update(1, 0.5, 0.01, 9, 0.001, force=True)
    text = out.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert "remaining 0:00:01" in text
    assert any("step      1" in r.getMessage() for r in caplog.records)
    assert any(r.levelno == logging.INFO and "finished" in r.getMessage() for r in caplog.records)


def test_progress_without_stream():
    prog = Progress(1.0, stream=None)
    assert prog.update(0, 0.0, 0.1, 5, 0.0).startswith("step      0")
    prog.close()


def test_probe_values_direct_and_tree_paths_agree(monkeypatch):
    import mfem_py.diagnostics as dg
    rng = np.random.default_rng(5)
    pts, vals = rng.random((500, 2)), rng.random(500)
    probes = rng.random((7, 2))
    direct = probe_values(pts, vals, probes, radius=0.1)
    monkeypatch.setattr(dg, "_DIRECT_PROBE_PAIRS", 0)
    tree = probe_values(pts, vals, probes, radius=0.1)
    assert np.allclose(direct, tree, rtol=1e-13, atol=0)
