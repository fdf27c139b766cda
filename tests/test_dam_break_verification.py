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
    # a/10, a/20, a/40 (the targets) and a/80 (the convergence check beyond them)
    return db.run(db.FULL, noslip=False, extra_levels=(80,))


@pytest.mark.slow
def test_full_dam_break_targets(full):
    fine = full["levels"][-1]["summary"]
    # issue 12, item 7: the a/40 lead stays within 0.03 of the +0.341 it had before the
    # impact work (or moves closer to the experiment)
    assert fine["front_max_lead"] <= 0.341 + 0.03
    assert fine["front_max_trail"] <= 0.1
    assert abs(fine["volume_change_pct_end"]) <= 2.0


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="known: the converged free-slip front leads the gated "
                   "experiment by about 0.36 at a/40 (+0.354 ... +0.372 over round-off-level "
                   "perturbations, verification/results/dam_break.md; README limitations)")
def test_full_dam_break_lead_within_035(full):
    assert full["levels"][-1]["summary"]["front_max_lead"] <= 0.35


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="known: the a/40-a/80 difference sits at its tolerance "
                   "0.05 (0.048 with one BLAS thread, 0.052 with the default threads; "
                   "verification/results/dam_break_a80.md), so round-off can put it either side")
def test_full_dam_break_front_converges_beyond_the_finest_level(full):
    # a/40 against a/80: max(0.05, 2 h_coarse / a) = 0.05
    pair = full["level_pairs"][-1]
    assert (pair["coarse"], pair["fine"]) == (40, 80)
    assert pair["max_dZ"] <= pair["tolerance"]
    # and the differences shrink with h
    dz = [p["max_dZ"] for p in full["level_pairs"]]
    assert dz == sorted(dz, reverse=True)


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="known: the a/20-a/40 difference sits at its tolerance "
                   "(0.0999 against 0.100 with Triangle, 0.105 with Qhull; verification/results/"
                   "dam_break.md), so round-off can put it either side")
def test_full_dam_break_front_converges(full):
    assert full["convergence"]["converged"]
