"""Dam-break driver and CLI: outputs written, readable and consistent."""
import json

import meshio
import numpy as np
import pytest

from mfem_py.cli import build_parser, main
from mfem_py.dambreak import compare_with_experiment, run_dam_break
from mfem_py.io import VTUSeries, read_csv


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("db")
    res = run_dam_break(out, resolution=6, T_end=0.6, frames=3)
    return out, res


def test_all_outputs_exist(run_dir):
    out, res = run_dir
    for name in ["timeseries.csv", "probes.csv", "front.png", "dam_break.gif", "run.json",
                 "vtu/dam_break.pvd", "snapshots/frame_000.png"]:
        assert (out / name).exists(), name
    steps = VTUSeries.read_pvd(out / "vtu" / "dam_break.pvd")
    assert len(steps) == 4 and steps[0][0] == 0.0


def test_vtu_carries_ids_and_fields(run_dir):
    out, res = run_dir
    steps = VTUSeries.read_pvd(out / "vtu" / "dam_break.pvd")
    m = meshio.read(out / "vtu" / steps[-1][1])
    for k in ("id", "velocity", "pressure", "is_wall", "free_surface"):
        assert k in m.point_data
    ids = m.point_data["id"]
    assert len(np.unique(ids)) == len(ids)


def test_timeseries_consistent_with_run(run_dir):
    out, res = run_dir
    cols = read_csv(out / "timeseries.csv")
    assert len(cols["t"]) == res.summary["steps"]
    assert np.all(np.diff(cols["t"]) > 0)
    assert cols["Z"][0] == pytest.approx(1.0, abs=0.05)
    meta = json.loads((out / "run.json").read_text())
    assert meta["params"]["resolution"] == 6
    assert meta["params"]["versions"]["numpy"]


def test_compare_with_experiment_on_the_data_itself():
    from mfem_py.data import load_martin_moyce_front
    T, Z = load_martin_moyce_front()
    d = compare_with_experiment(T, Z)
    assert d["front_rms"] == 0.0 and d["front_max_lead"] == 0.0
    d = compare_with_experiment(T, Z + 0.1)
    assert d["front_max_lead"] == pytest.approx(0.1) and d["front_rms"] == pytest.approx(0.1)


def test_cli_help_documents_units(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["dam-break", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for opt in ("--resolution", "--t-end", "--out", "--cfl", "--dt-max"):
        assert opt in text
    assert "(s)" in text and "(m)" in text


def test_cli_runs_and_reports(tmp_path, capsys):
    assert main(["dam-break", "--resolution", "5", "--t-end", "0.01", "--out", str(tmp_path),
                 "--frames", "2", "--no-vtu"]) == 0
    text = capsys.readouterr().out
    assert "outputs written to" in text and (tmp_path / "timeseries.csv").exists()


def test_cli_rejects_bad_resolution(capsys):
    with pytest.raises(SystemExit) as e:
        main(["dam-break", "--resolution", "0"])
    assert e.value.code == 2
    assert "error: argument --resolution: 0 is not a finite value >= 2" in capsys.readouterr().err


def test_failed_run_keeps_outputs(tmp_path, monkeypatch):
    from mfem_py import flow
    real_step = flow.FlowSolver.step

    def failing(self, dt=None):
        if self.step_count == 4:
            raise flow.FlowError(f"injected failure at step {self.step_count + 1}, t = {self.t} s")
        return real_step(self, dt)

    monkeypatch.setattr(flow.FlowSolver, "step", failing)
    with pytest.raises(flow.FlowError, match="step 5"):
        run_dam_break(tmp_path, resolution=5, T_end=1.0, frames=50)
    cols = read_csv(tmp_path / "timeseries.csv")
    assert len(cols["t"]) == 4
    meta = json.loads((tmp_path / "run.json").read_text())
    assert "injected failure" in meta["summary"]["error"]
    assert len(VTUSeries.read_pvd(tmp_path / "vtu" / "dam_break.pvd")) >= 2
    assert not list(tmp_path.rglob("*.tmp*"))


def test_dam_break_solver_is_the_examples_solver():
    import numpy as np
    from mfem_py.dambreak import dam_break_solver
    sol, tess0 = dam_break_solver(8)
    assert sol.h == 0.146 / 8
    # the tank's walls: 4a wide, 4a high (twice the column), open top
    assert np.allclose(sol.walls.walls[0].geometry.vertices,
                       [[0, 0.584], [0, 0], [0.584, 0], [0.584, 0.584]])
    h = 0.146 / 8
    # the t = 0 alpha-shape is the column (a x 2a) plus corner wall triangles of O(h^2)
    assert abs(tess0.volume - 0.146 * 0.292) <= h ** 2
    # the rest pressure with p = 0 on the free sides: positive inside, below rho g 2a
    # (maximum principle); the dry wall nodes at and above the column top carry the
    # pressure's (negative) extrapolation, as above the surface of a tank at rest
    s = sol.state
    p = s.p[s.x[:, 1] < 0.292 - 0.5 * h]
    assert p.max() > 0 and p.max() < 1000 * 9.81 * 0.292 and p.min() >= -1e-9
    assert s.p[s.fluid].min() >= -1e-9
    with pytest.raises(ValueError, match="resolution"):
        dam_break_solver(1)
