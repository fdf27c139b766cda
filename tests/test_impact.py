"""Through the impact (verification/impact.py): volume, cloud, mass and energy, wall pressure.

The default suite runs Lobovský's tank at H/15 to T = 4 (past the impact and the run-up) and,
with the friction scheme, to T = 8, and the Koshizuka & Oka tank at a/15 to T = 12 with the
sheet limit and separation; the slow tests run H/30 to T = 8 and the Koshizuka & Oka
tank to T = 12 with every bound.
"""
import pytest

from _scripts import load

from mfem_py.cases import dam_break, lobovsky
from mfem_py.schemes import scheme_options

impact = load("verification/impact.py")


def _common_bounds(s):
    assert s["error"] is None
    assert s["dV_max_pct"] <= 2.0                  # fluid volume at every step
    assert s["mass_change_max_pct"] <= 0.1         # node management moves mass, never makes it
    lo, hi = s["n_fluid_range_pct"]
    assert -25 <= lo and hi <= 25                  # volume not bought with insertion
    assert s["nn_min"] >= 0.2 and s["wall_min"] >= 0.2
    assert s["halved_pct"] < 1.0
    assert s["energy_max_rel"] <= 0.01             # KE + PE never above E0 by more than 1 %


def _summary(make_case, resolution, T_end, scheme="default"):
    """The run summary of ``make_case(resolution)`` to ``T_end`` with the named scheme."""
    case_kw, flow_kw = scheme_options(scheme)
    return impact.run_one(make_case(resolution, T_end=T_end, **case_kw), **flow_kw)["summary"]


def test_lobovsky_h15_through_the_impact():
    s = _summary(lobovsky, 15, 4.0)
    assert s["T_reached"] == pytest.approx(4.0)
    _common_bounds(s)
    assert s["nodes_lost"] == 0
    assert abs(s["first_rise"] - s["first_rise_exp"]) <= 0.05
    assert s["rms_H1"] <= 0.05 and s["rms_H3"] <= 0.05


def test_lobovsky_h15_friction_scheme_to_T8():
    # the fast version of the friction scheme's slow tests: the whole window at H/15 holds
    # the volume, mass, node-count, spacing, energy and level bounds and loses no node
    # (its coarse braked front is 0.08 late, as at H/20: not asserted, docs/impact.md)
    s = _summary(lobovsky, 15, 8.0, "friction")
    assert s["T_reached"] == pytest.approx(8.0)
    _common_bounds(s)
    assert s["nodes_lost"] == 0 and s["vmax_ratio"] <= 2.5
    assert s["nn_p1_min"] >= 0.5 * (1 - 1e-12)
    assert s["rms_H1"] <= 0.05 and s["rms_H3"] <= 0.05


@pytest.mark.parametrize("resolution", [15, pytest.param(20, marks=pytest.mark.slow)])
def test_koshizuka_oka_sheet_scheme_to_T12(resolution):
    # the friction scheme with the sheet limit, a separation band of the sheet's thickness
    # and insertion away from the surface (docs/impact.md, "The spacing floor at the wall
    # tops") holds items 1-3 and loses no node: at a/15 and a/20 none left in any of five
    # Courant numbers (0.23 ... 0.27); at a/20, C = 0.24 (not this one) reached 2.70
    # sqrt(2gH0), and the a/40 samples lose 0-2 nodes (neither asserted)
    s = _summary(dam_break, resolution, 12.0, "sheet")
    assert s["T_reached"] == pytest.approx(12.0)
    _common_bounds(s)
    assert s["nodes_lost"] == 0 and s["vmax_ratio"] <= 2.5
    assert s["nn_p1_min"] >= 0.5 * (1 - 1e-8)      # the spacing floor's passes run to the end


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="open (docs/impact.md): the sensor-1 medians over "
                   "T in [3, 5] lie 34-46 % above the experiment's, p1 is 0.465 h, KE + PE "
                   "peaks 2.1 % above E0 and a node leaves over the wall top")
def test_lobovsky_h30_to_T8():
    s = _summary(lobovsky, 30, 8.0)
    _common_bounds(s)
    assert s["nodes_lost"] == 0 and s["vmax_ratio"] <= 2.5 and s["nn_p1_min"] >= 0.5
    assert abs(s["first_rise"] - s["first_rise_exp"]) <= 0.05
    for m, e in zip(s["sensor_medians"], s["sensor_medians_exp"]):
        assert abs(m / e - 1) <= 0.25
    assert s["rms_H1"] <= 0.05 and s["rms_H3"] <= 0.05


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="open (docs/impact.md): max |dV| 2.12 %, the node "
                   "count +31.5 % (insertion at the free surface) and 11 nodes over the 4a "
                   "wall top")
def test_koshizuka_oka_a20_to_T12():
    s = _summary(dam_break, 20, 12.0)
    _common_bounds(s)
    assert s["nodes_lost"] == 0 and s["vmax_ratio"] <= 2.5


@pytest.fixture(scope="module")
def h30_friction():
    return _summary(lobovsky, 30, 8.0, "friction")


@pytest.fixture(scope="module")
def ko20_friction():
    return _summary(dam_break, 20, 12.0, "friction")


@pytest.mark.slow
def test_lobovsky_h30_friction_scheme_to_T8(h30_friction):
    # the scheme for impact flows (docs/impact.md): log-law wall function, dense-node
    # merge, 0.5 h spacing floor, full volume relaxation, no solved pressure under drops.
    # Asserted: the bounds that held in every sample measured (C = 0.125 ... 0.26); the
    # two that did not are the xfail test below
    s = h30_friction
    _common_bounds(s)
    assert s["nodes_lost"] == 0
    assert s["nn_p1_min"] >= 0.5 * (1 - 1e-12)     # pairs pushed to 0.5 h, up to round-off
    assert abs(s["first_rise"] - s["first_rise_exp"]) <= 0.05
    for m, e in list(zip(s["sensor_medians"], s["sensor_medians_exp"]))[1:]:
        assert abs(m / e - 1) <= 0.25
    assert s["rms_H1"] <= 0.05 and s["rms_H3"] <= 0.05


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="open (docs/impact.md): the run-up jet's fastest node "
                   "spikes to 1.98-2.79 sqrt(2gH0) (the solved wall rows under the one-node "
                   "sheet) and the window [2.5, 2.7] is 20-26 % low in four of five samples")
def test_lobovsky_h30_friction_scheme_speed_and_impact_window(h30_friction):
    s = h30_friction
    assert s["vmax_ratio"] <= 2.5
    assert abs(s["sensor_medians"][0] / s["sensor_medians_exp"][0] - 1) <= 0.25


@pytest.mark.slow
def test_koshizuka_oka_a20_friction_scheme_to_T12(ko20_friction):
    # the volume, node-count, spacing and energy bounds hold in the K&O tank with the
    # friction scheme in every sample measured; the node-loss, mass and speed bounds are
    # the xfail test below
    s = ko20_friction
    assert s["error"] is None and s["dV_max_pct"] <= 2.0
    lo, hi = s["n_fluid_range_pct"]
    assert -25 <= lo and hi <= 25
    assert s["nn_min"] >= 0.2 and s["wall_min"] >= 0.2 and s["halved_pct"] < 1.0
    assert s["energy_max_rel"] <= 0.01
    assert s["nn_p1_min"] >= 0.5 * (1 - 1e-12)


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="open (docs/impact.md): 0-7 nodes leave over the 4a "
                   "wall tops with their mass (up to 0.52 %), and the fastest node reaches "
                   "2.16-2.97 sqrt(2gH0) over three samples")
def test_koshizuka_oka_a20_friction_scheme_loses_no_node(ko20_friction):
    s = ko20_friction
    assert s["nodes_lost"] == 0 and s["mass_change_max_pct"] <= 0.1
    assert s["vmax_ratio"] <= 2.5


def test_friction_options_reach_the_friction_rows():
    # verification/impact.py --friction --friction-option sheet_suction=2: the option joins
    # the friction rows' flow options (the default rows keep theirs)
    import argparse
    args = argparse.Namespace(quick=True, remedies=False, levels=[15], ko=[], before=[],
                              friction=True, sph=False,
                              friction_option=[impact._option("sheet_suction=2"),
                                               impact._option("drop_film=false")])
    runs = impact._runs(args)
    opts = runs["MFEM friction, H/15"][2]
    assert opts["sheet_suction"] == 2.0 and opts["drop_film"] is False
    assert runs["MFEM, H/15"][2] == {}
    assert impact._option("alpha_contact=none") == ("alpha_contact", None)
    with pytest.raises(SystemExit):
        impact.main(["--friction-option", "sheet_suction"])
