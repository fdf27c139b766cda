"""Every mistake on the command line: one error line, a non-zero exit code, nothing written."""
import json

import pytest

from mfem_py.cli import main

#: Mistakes that argparse reports (its usage line, then "error: argument ...", exit 2).
ARGPARSE_MISTAKES = [
    ["--resolution", "1"], ["--resolution", "abc"], ["--resolution", "2.5"],
    ["--t-end", "-1"], ["--t-end", "0"], ["--t-end", "nan"], ["--t-end", "inf"],
    ["--cfl", "0"], ["--cfl", "5"], ["--alpha", "0"], ["--theta", "2"], ["--dt-max", "0"],
    ["--probes", "-1", "5"], ["--frames", "0"], ["--stabilization", "-1"],
    ["--stabilization", "nan"], ["--checkpoint-every", "0.05"], ["--checkpoint-every", "0"],
    ["--checkpoint-every", "-3"], ["--checkpoint-every", "0s"], ["--method", "fem"],
    ["--insert-omega", "0"], ["--insert-omega", "-0.8"], ["--insert-omega", "nan"],
]


@pytest.fixture
def cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _files(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


@pytest.mark.parametrize("args", ARGPARSE_MISTAKES, ids=" ".join)
def test_argparse_mistakes_give_the_usage_and_one_error_line(args, cwd, capsys):
    with pytest.raises(SystemExit) as e:
        main(["dam-break", *args])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: mfem-py dam-break")
    assert f"error: argument {args[0]}" in err and "Traceback" not in err
    assert _files(cwd) == []


def _error(args, capsys):
    rc = main(args)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("mfem-py: error:")]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_huge_resolution_is_refused_by_its_estimate(cwd, capsys):
    line = _error(["dam-break", "--resolution", "1000000"], capsys)
    assert "estimated above half of this machine's" in line and "--force" in line
    assert _files(cwd) == []


@pytest.mark.parametrize("target,message", [
    ("afile", "is an existing file"), ("afile/sub", "cannot create the output folder"),
    ("/proc/no/such/folder", "cannot create the output folder")])
def test_bad_output_folders(target, message, cwd, capsys):
    (cwd / "afile").write_text("mine")
    line = _error(["dam-break", "--resolution", "4", "--t-end", "0.01", "--out", target], capsys)
    assert message in line
    assert _files(cwd) == ["afile"] and (cwd / "afile").read_text() == "mine"


def test_probes_above_the_walls(cwd, capsys):
    assert "lies above the walls" in _error(["dam-break", "--probes", "5"], capsys)
    assert _files(cwd) == []


@pytest.mark.parametrize("text,message", [
    (None, "no such file"),
    ("name = [", "not valid TOML"),
    ("case = 'dam-break'\ncolour = 3\n", "colour"),
    ("case = 'dam-break'\nresolution = 1\n", "resolution must be >= 2"),
    ("case = 'dam-break'\nresolution = 'ten'\n", "resolution must be an integer"),
    ("name = 'x'\nh = 0.01\nt_end = 1\n", "missing key 'walls'"),
    ("name = 'x'\nh = -1\nt_end = 1\nwalls = [{kind = 'tank', width = 1, height = 1}]\n"
     "regions = [{kind = 'box', lower = [0, 0], upper = [0.5, 0.5]}]\n", "h must be positive"),
    ("case = 'hydrostatic'\nfluid = 3\n", "fluid"),
])
def test_bad_case_files(text, message, cwd, capsys):
    if text is not None:
        (cwd / "case.toml").write_text(text)
    assert message in _error(["run", "case.toml"], capsys)
    assert _files(cwd) == ([] if text is None else ["case.toml"])


def test_options_that_do_not_apply_to_case_files(cwd, capsys):
    (cwd / "case.toml").write_text("case = 'hydrostatic'\n")
    assert "--resolution applies to built-in cases" in _error(
        ["run", "case.toml", "--resolution", "4"], capsys)
    assert "--wall applies to built-in cases" in _error(
        ["run", "case.toml", "--wall", "noslip"], capsys)


def test_unknown_case_and_unsupported_method(cwd, capsys):
    assert "unknown case 'dambreak'" in _error(["run", "dambreak"], capsys)
    assert "SPH runs cases in one fixed rectangular tank" in _error(
        ["run", "dam-break-obstacle", "--method", "sph", "--t-end", "0.01"], capsys)
    assert _files(cwd) == []


def test_a_folder_with_other_files_is_refused(cwd, capsys):
    (cwd / "results").mkdir()
    (cwd / "results" / "notes.txt").write_text("mine")
    line = _error(["dam-break", "--resolution", "4", "--t-end", "0.01", "--out", "results"],
                  capsys)
    assert "not the outputs of an earlier mfem-py run (first: notes.txt)" in line
    assert "--overwrite" in line and _files(cwd) == ["results", "results/notes.txt"]


def test_resume_mistakes(cwd, capsys):
    assert "is not a folder" in _error(["resume", "nowhere"], capsys)
    (cwd / "empty").mkdir()
    assert "no checkpoint in empty" in _error(["resume", "empty"], capsys)
    (cwd / "bad" / "checkpoint").mkdir(parents=True)
    (cwd / "bad" / "checkpoint" / "checkpoint.json").write_text("{")
    assert "is not readable JSON" in _error(["resume", "bad"], capsys)
    (cwd / "bad" / "checkpoint" / "checkpoint.json").write_text(json.dumps({"format": "x"}))
    assert "is not an mfem_py checkpoint" in _error(["resume", "bad"], capsys)


def test_a_flow_error_is_one_line_with_the_outputs(cwd, capsys, monkeypatch):
    from mfem_py import flow
    real_step = flow.FlowSolver.step

    def failing(self, dt=None):
        if self.step_count == 3:
            raise flow.FlowError(f"injected at step {self.step_count + 1}")
        return real_step(self, dt)

    monkeypatch.setattr(flow.FlowSolver, "step", failing)
    rc = main(["dam-break", "--resolution", "4", "--t-end", "0.05", "--frames", "1",
               "--no-vtu", "--out", "o"])
    err = capsys.readouterr().err
    assert rc == 1 and "Traceback" not in err
    line, = [ln for ln in err.splitlines() if ln.startswith("mfem-py: error:")]
    assert "the run stopped: injected at step 4" in line and str(cwd / "o") in line
    meta = json.loads((cwd / "o" / "run.json").read_text())
    assert meta["status"] == "failed" and "injected" in meta["summary"]["error"]


def test_wall_function_and_dense_merge_reach_the_run(cwd):
    # the command-line choices end up in the solver: run.json records the wall
    # condition of every wall and the flow configuration
    import json
    from mfem_py.cli import main
    rc = main(["run", "lobovsky", "--resolution", "6", "--t-end", "0.02", "--frames", "1",
               "--no-vtu", "--wall", "wallfunction", "--dense-beta", "0.5", "--spread-gamma", "0.5",
               "--out", "o"])
    assert rc == 0
    meta = json.loads((cwd / "o" / "run.json").read_text())
    assert meta["params"]["config"]["dense_beta"] == 0.5
    assert meta["params"]["config"]["spread_gamma"] == 0.5
    assert {w["condition"] for w in meta["params"]["case"]["walls"]} == {"WallFunction"}


def test_insertion_threshold_reaches_the_solver(cwd):
    # --insert-omega sets FlowConfig.insert_omega (run.json); without it the default 1.0 holds
    import json
    from mfem_py.cli import main
    base = ["run", "lobovsky", "--resolution", "6", "--t-end", "0.02", "--frames", "1",
            "--no-vtu", "--scheme", "friction"]
    assert main(base + ["--insert-omega", "0.8", "--out", "a"]) == 0
    assert main(base + ["--out", "b"]) == 0
    a, b = (json.loads((cwd / d / "run.json").read_text())["params"]["config"] for d in "ab")
    assert a["insert_omega"] == 0.8 and b["insert_omega"] == 1.0


def test_friction_scheme_sets_its_options_and_explicit_ones_win(cwd):
    import json
    from mfem_py.cli import main
    from mfem_py.schemes import SCHEMES
    base = ["run", "lobovsky", "--resolution", "6", "--t-end", "0.02", "--frames", "1",
            "--no-vtu", "--scheme", "friction"]
    assert main(base + ["--out", "a"]) == 0
    assert main(base + ["--dense-beta", "0.3", "--out", "b"]) == 0
    a, b = (json.loads((cwd / d / "run.json").read_text())["params"] for d in "ab")
    fr = SCHEMES["friction"]
    for key, value in fr.items():  # every flow option of the scheme reaches the solver
        if key != "wall":
            assert a["config"][key] == value, key
    assert {w["condition"] for w in a["case"]["walls"]} == {"WallFunction"}
    assert b["config"]["dense_beta"] == 0.3 and b["config"]["spread_gamma"] == 0.5


def test_sheet_scheme_reaches_the_solver_with_the_friction_options(cwd):
    import json
    from mfem_py.cli import main
    from mfem_py.schemes import SCHEMES
    rc = main(["run", "lobovsky", "--resolution", "6", "--t-end", "0.02", "--frames", "1",
               "--no-vtu", "--scheme", "sheet", "--out", "o"])
    assert rc == 0
    config = json.loads((cwd / "o" / "run.json").read_text())["params"]["config"]
    for key, value in SCHEMES["sheet"].items():  # False (no insertion at the surface) too
        if key != "wall":
            assert config[key] == value, key


def test_scheme_is_refused_for_sph(cwd, capsys):
    from mfem_py.cli import main
    rc = main(["run", "lobovsky", "--method", "sph", "--scheme", "friction", "--out", "o"])
    assert rc == 2
    assert "--scheme friction is an MFEM option set" in capsys.readouterr().err
    assert not (cwd / "o").exists()
