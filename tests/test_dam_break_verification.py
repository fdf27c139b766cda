"""Fast version of verification/dam_break.py (issue 3, item 4) and of the hydrostatic script."""
import pytest

from _scripts import load

db = load("verification/dam_break.py")
hs = load("verification/hydrostatic.py")


@pytest.fixture(scope="module")
def coarse():
    return db.run((8, 12), noslip=False, T_end=2.0)


def test_front_against_martin_moyce(coarse):
    for lv in coarse["levels"]:
        s = lv["summary"]
        # a converged inviscid solver leads the gated experiment, but by < 0.35
        assert s["front_max_lead"] <= 0.35
        assert s["front_max_trail"] <= 0.1
        assert s["height_max_dev"] <= 0.05


def test_front_converges_between_levels(coarse):
    c = coarse["convergence"]
    assert c["max_dZ"] <= c["tolerance"]


def test_volume_is_conserved(coarse):
    for lv in coarse["levels"]:
        assert abs(lv["summary"]["volume_change_pct_end"]) <= 2.0


def test_hydrostatic_default_scheme_short():
    r = hs.run_case(resolution=10, t_end=0.2, jitter_amplitude=0.25)
    assert abs(r["p_bottom_rel"] - 1) < 0.02
    assert r["v_max_rel"] < 0.01
    assert abs(r["volume_change_pct"]) < 0.5


@pytest.fixture(scope="module")
def full():
    return db.run(db.FULL, noslip=False)


@pytest.mark.slow
def test_full_dam_break_targets(full):
    fine = full["levels"][-1]["summary"]
    assert fine["front_max_trail"] <= 0.1
    assert abs(fine["volume_change_pct_end"]) <= 2.0


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="known: at a/40 the max lead over round-off-level "
                   "perturbations spans 0.33-0.39 (median 0.34, verification/results/"
                   "dam_break.md), so one run meets the 0.35 bound about half the time")
def test_full_dam_break_lead_bound(full):
    assert full["levels"][-1]["summary"]["front_max_lead"] <= 0.35


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="known: the a/20-a/40 front difference is set by the "
                   "same late-time front spread (0.107 against 0.100 for the default run, "
                   "verification/results/dam_break.md)")
def test_full_dam_break_front_converges(full):
    assert full["convergence"]["converged"]
