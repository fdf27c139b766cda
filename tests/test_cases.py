"""The case model and the driver: built-in cases, TOML files, references, new geometries."""
import json

import numpy as np
import pytest

from mfem_py.cases import (Box, Case, CaseFileError, case_from_dict, dam_break,
                           dam_break_obstacle, get_case, hydrostatic, list_cases, load_case,
                           lobovsky, wavemaker)
from mfem_py.driver import make_simulation, run
from mfem_py.reference import (NO_REFERENCE, DamBreakReference, LobovskyReference, first_rise,
                               reference_for)


def _Z(res):
    return np.asarray(res.series["T"]), np.asarray(res.series["Z"])


def _max_dZ(a, b, T_max=3.0):
    Tg = np.linspace(0.1, T_max, 60)
    return float(np.abs(np.interp(Tg, *_Z(a)) - np.interp(Tg, *_Z(b))).max())


def test_column_at_the_right_wall_mirrors_the_left_wall_run():
    """Mirrored, only Delaunay tie-breaks differ: the front stays within the spread that
    changing the Delaunay library alone gives (a/10 to T = 3)."""
    left = run(dam_break(10), "mfem")
    right = run(dam_break(10, side="right"), "mfem")
    qhull = run(dam_break(10), "mfem", delaunay="qhull")
    spread = _max_dZ(left, qhull)
    assert 0.0 < _max_dZ(left, right) <= spread + 0.01
    lead = {k: r.summary["front_max_lead"] for k, r in (("L", left), ("R", right), ("Q", qhull))}
    assert abs(lead["R"] - lead["L"]) <= abs(lead["Q"] - lead["L"]) + 0.01
    # the right-wall column is measured from the right wall: it starts at Z = 1, H = 1
    assert right.series["Z"][0] == pytest.approx(1.0, abs=0.05)
    assert right.summary["height_rms"] == pytest.approx(left.summary["height_rms"], abs=0.01)


def test_no_fluid_node_ever_enters_the_obstacle():
    # a low obstacle and a long run: the surge runs over it and back
    case = dam_break_obstacle(10, obstacle=(0.3, 0.36, 0.03), T_end=4.0)
    obstacle = case.walls.walls[1].geometry
    sim = make_simulation(case, "mfem")
    worst, reached = 0, 0.0
    while sim.t < case.t_end * (1 - 1e-12):
        sim.advance(case.t_end)
        s = sim.solver.state
        worst = max(worst, int(obstacle.contains(s.x[s.fluid]).sum()))
        reached = max(reached, float(s.x[s.fluid, 0].max()))
    assert worst == 0
    assert reached > case.geometry["obstacle"][1]  # the surge has passed over it


def test_a_piston_raises_the_mean_level_by_the_displaced_area_over_the_width():
    L, H, stroke = 0.6, 0.1, 0.1
    case = wavemaker(depth=H, length=L, resolution=10, stroke=stroke, speed=0.2, t_end=0.55)
    sim = make_simulation(case, "mfem")
    level0 = sim.V0 / L
    while sim.t < case.t_end * (1 - 1e-12):
        row = sim.advance(case.t_end)
    s = sim.solver.state
    piston = s.x[s.wall_id == 1, 0].min()
    assert piston == pytest.approx(stroke, rel=1e-9)
    rise = row["volume"] / (L - piston) - level0
    assert rise == pytest.approx(level0 * stroke / (L - stroke), rel=0.01)
    # no fluid node behind the piston
    assert s.x[s.fluid, 0].min() > piston


def test_references_follow_the_geometry():
    assert isinstance(reference_for(dam_break(10)), DamBreakReference)
    assert isinstance(reference_for(dam_break(10, side="right")), DamBreakReference)
    assert isinstance(reference_for(lobovsky(10)), LobovskyReference)
    # a square column (n^2 = 1) is not Martin & Moyce's n^2 = 2 experiment
    assert reference_for(dam_break(10, column_height=0.146)) is None
    res = run(dam_break(4, column_height=0.146, t_end=0.01), "mfem")
    assert res.summary["reference"] == NO_REFERENCE and "front_rms" not in res.summary


def test_first_rise_is_the_first_sample_above_the_level():
    # the experiment's own record: its first sample above 0.5 rho g H is at T = 2.445 (the
    # issue's reference); a pressure that stays at or below the level has no rise
    from mfem_py.data import load_lobovsky_pressure
    Te, Pe, _ = load_lobovsky_pressure()
    assert first_rise(Te, Pe) == pytest.approx(2.445, abs=5e-4)
    T = np.array([0.0, 1.0, 2.0, 3.0])
    assert first_rise(T, [0.0, 0.5, 0.7, 0.2]) == 2.0
    assert np.isnan(first_rise(T, [0.0, 0.5, 0.5, 0.2]))


def test_lobovsky_case_geometry_and_gauges():
    case = lobovsky(15)
    assert case.h == pytest.approx(0.02)
    g = case.walls.walls[0].geometry
    assert np.allclose(g.vertices, [[0, 0.6], [0, 0], [1.61, 0], [1.61, 0.6]])
    s = case.mfem_state()
    # 1.61 m is not a multiple of h: the floor's spacing adapts (80 intervals of 0.020125 m)
    floor = np.sort(s.x[s.is_wall & (s.x[:, 1] == 0.0), 0])
    assert len(floor) == 81 and np.allclose(np.diff(floor), 1.61 / 80)
    assert [p.name for p in case.probes] == ["T", "H1", "H3", "Z"]
    assert case.pressure_probes[0].point == (1.61, 0.003)
    sim = make_simulation(case, "mfem")
    assert case.probes[1].measure(sim) == pytest.approx(1.0)   # H1 is in the column
    assert case.probes[2].measure(sim) == 0.0                  # H3 is dry at t = 0


def test_case_file_builtin_and_written_out(tmp_path):
    f = tmp_path / "db.toml"
    f.write_text('case = "dam-break"\nresolution = 6\nside = "right"\n')
    case = load_case(f)
    assert case.params["side"] == "right" and case.h == pytest.approx(0.146 / 6)
    g = tmp_path / "tank.toml"
    g.write_text("""
name = "box"
t_end = 0.01
h = 0.01
[[walls]]
kind = "tank"
width = 0.4
height = 0.3
[[walls]]
kind = "rectangle"
lower = [0.3, 0.0]
upper = [0.35, 0.05]
[[regions]]
kind = "box"
lower = [0.0, 0.0]
upper = [0.4, 0.08]
[[probes]]
kind = "pressure"
name = "p_mid"
point = [0.1, 0.04]
""")
    case = load_case(g)
    assert len(case.walls) == 2 and case.pressure_probes[0].name == "p_mid"
    res = run(case, "mfem")
    # water at rest over a submerged obstacle; half-way down: rho g H/2 (a kernel mean
    # of a linear field inside the fluid)
    assert res.probes["p_mid"][-1] == pytest.approx(1000 * 9.81 * 0.04, rel=0.01)
    assert max(res.series["max_speed"]) < 1e-6
    assert res.summary["reference"] == NO_REFERENCE


@pytest.mark.parametrize("text, match", [
    ('case = "dam-brake"', "unknown case 'dam-brake'"),
    ('case = "dam-break"\nresolution = 1', "resolution must be >= 2"),
    ('case = "dam-break"\ncolour = 3', "colour"),
    ('t_end = 1.0\nh = 0.01\n[[walls]]\nkind = "tank"\nwidth = 1.0', "missing key 'height'"),
    ('t_end = 1.0\nh = 0.01\nwalls = []\nregions = []', "at least one fluid region"),
    ('t_end = -1.0\nh = 0.01\nwalls = []\n[[regions]]\nkind = "box"\nlower = [0, 0]\n'
     'upper = [1, 1]', "t_end must be positive"),
    ('t_end = = 1', "not valid TOML"),
    ('size = 3', "unknown key"),
])
def test_bad_case_files_are_named(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(CaseFileError, match=match):
        load_case(f)


def test_case_validation():
    with pytest.raises(ValueError, match="side"):
        dam_break(10, side="top")
    with pytest.raises(ValueError, match="wider"):
        dam_break(10, column_width=1.0, tank_width=0.5)
    with pytest.raises(TypeError, match="resolution"):
        dam_break("10")
    with pytest.raises(ValueError, match="unknown case"):
        get_case("sloshing")
    with pytest.raises(ValueError, match="probe height"):
        dam_break(10, probe_heights=(1.0,))
    names = [n for n, _ in list_cases()]
    assert {"dam-break", "lobovsky", "hydrostatic", "wavemaker"} <= set(names)


def test_hydrostatic_case_runs_at_rest():
    res = run(hydrostatic(resolution=10, t_end=0.05), "mfem")
    assert max(res.series["max_speed"]) < 1e-9
    assert res.probes["p_floor"][-1] == pytest.approx(1000 * 9.81 * 0.1, rel=0.02)


def test_cli_list_and_run(tmp_path, capsys):
    from mfem_py.cli import main
    assert main(["list"]) == 0
    assert "lobovsky" in capsys.readouterr().out
    assert main(["run", "hydrostatic", "--resolution", "5", "--t-end", "0.005", "--frames", "1",
                 "--no-vtu", "--out", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["params"]["case"]["kind"] == "hydrostatic"
    assert meta["summary"]["reference"] == NO_REFERENCE
    assert meta["params"]["delaunay"] in ("triangle", "qhull")
    assert main(["run", "nosuch"]) == 2
    assert "unknown case 'nosuch'" in capsys.readouterr().err


def test_gravity_current_case_runs_the_lock_release_with_sph():
    from mfem_py.cases import gravity_current
    from mfem_py.sph.gravity_current import fit_front_speed, run_lock_release
    case = gravity_current(dx=0.04, t_end=2.4)
    res = run(case, "sph", sample_dt=0.02)
    U, _ = fit_front_speed(res.series["t"], res.series["x_front"])
    ref = run_lock_release(dx=0.04, t_end=2.4, output_dt=0.02)
    assert U == pytest.approx(ref["U_sph"], rel=1e-9)   # the same solver, the same samples
    assert 0.3 * ref["U_theory"] < U < ref["U_theory"]
    assert np.ptp(res.series["mass"]) == 0.0
    with pytest.raises(ValueError, match="MFEM runs one fluid"):
        make_simulation(case, "mfem")


def test_cli_runs_a_case_file_with_an_obstacle_and_the_column_at_the_right_wall(tmp_path):
    # the column collapses leftwards from the right wall towards an obstacle on the floor
    from mfem_py.cli import main
    from mfem_py.io import read_csv
    f = tmp_path / "case.toml"
    f.write_text("""
name = "right_column"
t_end = 0.15
h = 0.02
frames = 2
[[walls]]
kind = "tank"
width = 0.6
height = 0.4
[[walls]]
kind = "rectangle"
lower = [0.1, 0.0]
upper = [0.16, 0.06]
[[regions]]
kind = "box"
lower = [0.4, 0.0]
upper = [0.6, 0.2]
""")
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out)]) in (0, None)
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "finished"
    rows = read_csv(out / "timeseries.csv")
    # mass exact, volume within the default scheme's bound
    assert max(abs(float(r)) for r in rows["mass_change_pct"]) < 1e-9
    assert max(abs(float(r)) for r in rows["volume_change_pct"]) < 2.0
    import meshio
    vtus = sorted((out / "vtu").glob("*.vtu"))
    first, last = meshio.read(vtus[0]), meshio.read(vtus[-1])
    x0 = first.points[first.point_data["is_wall"] == 0]
    x1 = last.points[last.point_data["is_wall"] == 0]
    # the box is filled up to one spacing from the wall, whose nodes sit on x = 0.6
    assert x0[:, 0].min() == pytest.approx(0.4) and x0[:, 0].max() == pytest.approx(0.58)
    # the surge runs left from the right wall: a front speed of order 2 sqrt(gH) = 2.8 m/s
    # (Ritter) covers ~0.2 m in 0.15 s, so it has not reached the obstacle (x <= 0.16) yet
    assert 0.2 < x1[:, 0].min() < 0.35 and x1[:, 0].max() == pytest.approx(0.6, abs=0.02)
    inside = (x1[:, 0] > 0.1) & (x1[:, 0] < 0.16) & (x1[:, 1] < 0.06)
    assert not inside.any()
