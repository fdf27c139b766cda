"""Bad arguments to the API: ValueError (TypeError for a wrong type) naming the argument."""
import numpy as np
import pytest

from mfem_py import cases, scheme_options
from mfem_py.flow import FlowConfig, FluidProperties, ParticleState
from mfem_py.solvers import AMGCG, linear_solver


def _state(n=4, **change):
    kw = dict(ids=np.arange(n), x=np.random.default_rng(0).random((n, 2)), v=np.zeros((n, 2)),
              p=np.zeros(n), is_wall=np.zeros(n, bool), wall_normal=np.zeros((n, 2)))
    kw.update(change)
    return ParticleState(**kw)


VALUE_ERRORS = [
    ("gravity", lambda: FluidProperties(gravity=(0.0, 0.0))),
    ("stabilization", lambda: FlowConfig(h=0.01, stabilization=-1)),
    ("stabilization", lambda: FlowConfig(h=0.01, stabilization=float("nan"))),
    ("max_halvings", lambda: FlowConfig(h=0.01, max_halvings=-1)),
    ("dt_min", lambda: FlowConfig(h=0.01, dt_min=-1)),
    ("insert_every", lambda: FlowConfig(h=0.01, insert_every=0)),
    ("cfl", lambda: FlowConfig(h=0.01, cfl=5)),
    ("theta", lambda: FlowConfig(h=0.01, theta=2)),
    ("spread_gamma", lambda: FlowConfig(h=0.01, spread_gamma=-0.5)),
    ("spread_gamma", lambda: FlowConfig(h=0.01, spread_gamma=0.3)),  # below the merge's 0.4
    ("scheme", lambda: scheme_options("inviscid")),
    ("alpha_contact", lambda: FlowConfig(h=0.01, alpha_contact=1.5)),  # above alpha 1.25
    ("rtol", lambda: AMGCG(rtol=0)),
    ("rtol", lambda: AMGCG(rtol=-1e-8)),
    ("rtol", lambda: linear_solver(("amg", {"rtol": 0}))),
    ("x", lambda: _state(x=np.zeros((3, 2)))),
    ("v", lambda: _state(v=np.zeros((3, 2)))),
    ("p", lambda: _state(p=np.zeros(5))),
    ("ids", lambda: _state(ids=np.zeros(4, int))),
    ("h", lambda: cases.dam_break_state(0)),
    ("h", lambda: cases.dam_break_state(float("inf"))),
    ("resolution", lambda: cases.dam_break(resolution=1)),
    ("probe", lambda: cases.dam_break(probe_heights=(-1.0,))),
    ("t_end", lambda: cases.hydrostatic(t_end=0)),
]

TYPE_ERRORS = [
    ("h", lambda: FlowConfig(h="0.01")),
    ("alpha", lambda: FlowConfig(h=0.01, alpha="1.25")),
    ("insert_every", lambda: FlowConfig(h=0.01, insert_every=1.5)),
    ("insert_surface", lambda: FlowConfig(h=0.01, insert_surface=0)),
    ("density", lambda: FluidProperties(density="1000")),
    ("h", lambda: cases.dam_break_state("0.01")),
    ("resolution", lambda: cases.dam_break(resolution="10")),
    ("t_end", lambda: cases.dam_break(t_end="1")),
]


@pytest.mark.parametrize("name,make", VALUE_ERRORS, ids=[n for n, _ in VALUE_ERRORS])
def test_value_errors_name_the_argument(name, make):
    with pytest.raises(ValueError, match=name):
        make()


@pytest.mark.parametrize("name,make", TYPE_ERRORS, ids=[n for n, _ in TYPE_ERRORS])
def test_type_errors_name_the_argument(name, make):
    with pytest.raises(TypeError, match=name):
        make()


def test_run_options_are_checked_before_anything_is_written(tmp_path):
    import mfem_py
    case = cases.get_case("dam-break", resolution=4, t_end=0.01)
    with pytest.raises(ValueError, match="checkpoint_every"):
        mfem_py.run(case, "mfem", tmp_path / "o", checkpoint_every=0)
    with pytest.raises(TypeError, match="checkpoint_every"):
        mfem_py.run(case, "mfem", tmp_path / "o", checkpoint_every="10")
    with pytest.raises(ValueError, match="cfl"):
        mfem_py.run(case, "mfem", tmp_path / "o", cfl=0)
    assert not (tmp_path / "o").exists()
