"""SPH dam break (Koshizuka & Oka geometry) against Martin & Moyce, coarse."""
import numpy as np
import pytest

from mfem_py.data import load_martin_moyce_front
from mfem_py.sph.dam_break import run_sph_dam_break

A = 0.146


@pytest.mark.parametrize("wall", ["fixed", "repulsive", "reflection"])
def test_dam_break_front_follows_martin_moyce(wall):
    # dx = a/10 (200 fluid particles), t <= 0.2 s (T <= 2.3); measured max
    # |Z - Z_MM| over 1 < T < 2.3: fixed 0.086, repulsive 0.115, reflection 0.243
    r = run_sph_dam_break(None, resolution=10, wall=wall, t_end=0.2, sample_dt=0.01)
    s = {k: np.asarray(v) for k, v in r.series.items()}
    T, Z = s["T"], s["Z"]
    assert Z[0] == pytest.approx(1.0) and s["H"][0] == pytest.approx(1.0)
    T_mm, Z_mm = map(np.asarray, load_martin_moyce_front())
    sel = (T > 1.0) & (T < 2.3)
    assert np.abs(Z[sel] - np.interp(T[sel], T_mm, Z_mm)).max() < 0.3
    assert np.all(np.diff(Z) >= -1e-12)
    assert np.ptp(s["mass"]) == 0.0
    E = s["kinetic_energy"] + s["potential_energy"] + s["internal_energy"]
    assert 0.0 < 1 - E[-1] / E[0] < 0.15          # dissipation by the artificial viscosity
    assert len(r.probes) == 4 and len(r.probes["p_0.01m"]) == len(T)
    assert r.summary["steps"] > 0 and r.summary["cpu_s"] > 0


def test_vtu_output_roundtrip(tmp_path):
    import meshio

    from mfem_py.sph.dam_break import dam_break_solver
    from mfem_py.sph.output import vtu_callback

    s = dam_break_solver(dx=A / 8, wall="fixed")
    cb = vtu_callback(tmp_path, name="sph")
    s.run(0.004, cb, output_dt=0.002)
    assert len(cb.series) == 3 and (tmp_path / "sph.pvd").exists()
    m = meshio.read(tmp_path / "sph_00002.vtu")
    assert np.allclose(m.points[:, :2], s.p.x)
    assert np.allclose(m.point_data["pressure"], s.pressure())
    assert np.array_equal(m.point_data["id"], s.p.ids)


# ---------------------------------------------------------------- driver + CLI

G = 9.81


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """``mfem-py dam-break --method sph`` at a/6 for 0.03 s (T = 0.35)."""
    from mfem_py.cli import main

    out = tmp_path_factory.mktemp("sph_cli")
    rc = main(["dam-break", "--method", "sph", "--resolution", "6", "--t-end", "0.03",
               "--frames", "2", "--out", str(out)])
    return rc, out


def test_cli_sph_writes_every_output(cli_run, capsys):
    import json

    import meshio

    from mfem_py.io import VTUSeries, read_csv

    rc, out = cli_run
    assert rc == 0
    for name in ["timeseries.csv", "probes.csv", "front.png", "dam_break.gif", "run.json",
                 "vtu/dam_break.pvd", "snapshots/frame_000.png", "snapshots/frame_002.png"]:
        assert (out / name).exists(), name
    steps = VTUSeries.read_pvd(out / "vtu" / "dam_break.pvd")
    dt_max = 0.25 * 1.3 * A / 6 / (10 * np.sqrt(2 * G * 2 * A))    # 0.25 h / c0
    # frames at the first step at or after each output time (as the MFEM driver)
    assert [t for t, _ in steps] == pytest.approx([0.0, 0.015, 0.03], abs=dt_max)
    m = meshio.read(out / "vtu" / steps[-1][1])
    for k in ("id", "velocity", "pressure", "density", "is_wall"):
        assert k in m.point_data, k
    assert len(np.unique(m.point_data["id"])) == len(m.points)
    meta = json.loads((out / "run.json").read_text())
    p, s = meta["params"], meta["summary"]
    assert p["method"] == "sph" and p["wall"] == "fixed"
    assert p["dx"] == pytest.approx(A / 6) and p["smoothing_length"] == pytest.approx(1.3 * A / 6)
    assert p["n_fluid"] == 6 * 12 and p["versions"]["numpy"]
    assert s["t"] == pytest.approx(0.03) and s["steps"] > 0
    cols = read_csv(out / "timeseries.csv")
    assert cols["t"][0] == 0.0 and cols["t"][-1] == pytest.approx(0.03)
    assert cols["Z"][0] == pytest.approx(1.0) and cols["H"][0] == pytest.approx(1.0)
    # mass is carried by the particles: constant to round-off
    assert np.max(np.abs(cols["mass_change_pct"])) <= 1e-10
    # t = 0.03 s is before the front reaches the far wall: the probes see no fluid
    pr = read_csv(out / "probes.csv")
    assert set(pr) == {"t", "p_0.01m", "p_0.05m", "p_0.1m"}
    assert np.all(np.asarray(pr["p_0.01m"]) == 0.0)


def test_cli_sph_prints_the_mfem_summary_lines(tmp_path, capsys):
    from mfem_py.cli import main

    rc = main(["dam-break", "--method", "sph", "--resolution", "4", "--t-end", "0.005",
               "--frames", "1", "--no-vtu", "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "dam break (sph, h = a/4)" in text and "front vs Martin & Moyce" in text
    assert "outputs written to" in text and "timeseries" in text
    assert not (tmp_path / "vtu").exists()


def test_result_structure_matches_the_mfem_driver(tmp_path):
    from mfem_py.dambreak import DamBreakResult, run_dam_break
    from mfem_py.sph.dam_break import run_sph_dam_break

    mf = run_dam_break(tmp_path / "mfem", resolution=6, t_end=0.01, frames=1)
    sp = run_sph_dam_break(tmp_path / "sph", resolution=6, t_end=0.01, frames=1)
    assert isinstance(sp, DamBreakResult)
    assert set(sp.files) == set(mf.files)
    assert set(sp.probes) == set(mf.probes)
    mfem_only_series = {"cg_iterations", "halvings", "removed", "wall_corrections",
                        "domain_volume", "isolated_volume", "dissipation", "correction_energy",
                        "management_energy"}
    assert set(mf.series) - mfem_only_series <= set(sp.series)
    mfem_only_summary = {"removed_nodes", "wall_corrections", "merged_nodes", "inserted_nodes",
                         "sheet_clips", "E0"}
    assert set(mf.summary) - mfem_only_summary <= set(sp.summary)
    mfem_only_params = {"alpha", "theta", "stabilization", "dt_max",  # alpha: alpha-shape
                        "config", "pressure_solver", "delaunay"}
    assert set(mf.params) - mfem_only_params <= set(sp.params)
    assert sp.params["h"] == mf.params["h"] == pytest.approx(A / 6)
    assert sp.params["n_fluid"] == 6 * 12       # one particle per dx x dx cell
    for k in sp.series:
        assert len(sp.series[k]) == len(sp.probes["t"])


def test_sph_steps_obey_the_cfl_limit():
    from mfem_py.sph.dam_break import run_sph_dam_break

    r = run_sph_dam_break(None, resolution=6, t_end=0.02, sample_dt=0.0)
    c0 = r.params["c0"]
    assert c0 == pytest.approx(10 * np.sqrt(2 * G * 2 * A))
    dt = np.asarray(r.series["dt"][1:])
    assert len(dt) == r.summary["steps"]        # sample_dt = 0: every step
    # dt <= 0.25 h / c0 (c_max >= c0 below the surface)
    assert dt[:-1].max() <= 0.25 * r.params["smoothing_length"] / c0 * (1 + 1e-9)
    assert np.sum(dt) == pytest.approx(0.02)


def test_run_sph_dam_break_rejects_bad_input():
    from mfem_py.sph.dam_break import run_sph_dam_break

    with pytest.raises(ValueError, match="resolution"):
        run_sph_dam_break(None, resolution=1)
    with pytest.raises(ValueError, match="wall model"):
        run_sph_dam_break(None, resolution=4, wall="slip")
    with pytest.raises(ValueError, match="t_end"):
        run_sph_dam_break(None, resolution=4, t_end=-1.0)


def test_example_writes_the_mfem_sph_front_figure(tmp_path, capsys):
    from _scripts import load

    ex = load("examples/sph_dam_break_2d.py")
    rc = ex.main(["--resolution", "4", "--t-end", "0.01", "--frames", "1", "--no-vtu",
                  "--out", str(tmp_path)])
    assert rc == 0
    for name in ("front_mfem_sph.png", "front.png", "timeseries.csv", "run.json"):
        assert (tmp_path / name).exists(), name
    assert "MFEM (h = a/4)" in capsys.readouterr().out
