"""verification/method_comparison.py: MFEM vs SPH on the dam break, numbers against physics."""
import json

import numpy as np
import pytest

from _scripts import load

mc = load("verification/method_comparison.py")

T_QUICK = 2.0   # the front is at Z ~ 2.3-2.6, far from the far wall (Z = 4)


@pytest.fixture(scope="module")
def quick():
    """The --quick comparison: a/8 (128 fluid particles / nodes) to T = 2."""
    return mc.run((8,), T_end=T_QUICK)


def _by_label(result):
    return {r["label"]: r for r in result["runs"]}


def test_quick_runs_every_method(quick):
    runs = _by_label(quick)
    assert set(runs) == {"MFEM", "SPH fixed", "SPH repulsive", "SPH reflection"}
    for r in runs.values():
        assert r["error"] is None
        assert r["T_reached"] == pytest.approx(T_QUICK, rel=1e-9)
        assert r["h"] == pytest.approx(0.146 / 8)
        assert r["n_fluid"] == 8 * 16


def test_quick_fronts_follow_martin_moyce(quick):
    # Z_sim - Z_exp within [-0.1, +0.45] at the 7 Table-2 points with T <= 2: the
    # experiment's gate takes time to lift, so an instantaneous release leads the
    # measured front (the gate lifts late; measured leads 0.06-0.20 at a/8) but must not trail it
    for r in quick["runs"]:
        assert r["front_points"] == 7
        assert r["front_max_lead"] <= 0.45, r["label"]
        assert r["front_max_trail"] <= 0.1, r["label"]
        assert r["front_rms"] <= 0.3, r["label"]
        assert r["height_max_dev"] <= 0.1, r["label"]
        Z = np.asarray(r["curves"]["Z"])
        assert Z[0] == pytest.approx(1.0)
        assert 2.0 < Z[-1] < 3.0          # Martin & Moyce: Z(T = 2) = 2.33 +- gate delay


def test_quick_conservation(quick):
    runs = _by_label(quick)
    for wall in mc.SPH_WALLS:
        r = runs[f"SPH {wall}"]
        # particles carry fixed masses and none is removed
        assert r["mass_rel_change_max"] <= 1e-12
        # weak compressibility: c0 = 10 u_max, so |drho/rho0| ~ Ma^2 ~ 1 % in the bulk
        assert abs(r["volume_change_pct_T3"]) < 1.0
        assert r["max_abs_volume_change_pct"] < 1.0
        assert r["max_density_dev_pct"] < 5.0
    # MFEM alpha-shape volume within 2 % (measured 0.7 % at a/8)
    assert runs["MFEM"]["max_abs_volume_change_pct"] < 2.0


def test_quick_probes_see_no_fluid_before_the_impact(quick):
    # at T = 2 the front is at Z < 3: the far-wall probes (Z = 4) are still dry
    for r in quick["runs"]:
        for m in r["probes"].values():
            assert np.isnan(m["T_impact"])
            assert m["p_max"] == 0.0 and m["p_min"] == 0.0


def test_quick_sph_steps_respect_the_acoustic_limit(quick):
    # dt <= 0.25 h_SPH / c0 with c0 = 10 sqrt(2 g 2a): at least t_end c0 / (0.25 h) steps
    t_end = T_QUICK / mc.TSCALE
    for wall in mc.SPH_WALLS:
        r = _by_label(quick)[f"SPH {wall}"]
        assert r["c0"] == pytest.approx(10 * np.sqrt(2 * 9.81 * 0.292))
        assert r["steps"] >= t_end * r["c0"] / (0.25 * r["smoothing_length"]) * (1 - 1e-9)
    # MFEM's CFL step is limited by the flow speed only: far fewer steps
    assert _by_label(quick)["MFEM"]["steps"] < _by_label(quick)["SPH fixed"]["steps"] / 3


def test_quick_outputs(quick, tmp_path):
    mc.write(quick, tmp_path)
    for ext in ("md", "json", "png"):
        assert (tmp_path / f"method_comparison.{ext}").exists()
    md = (tmp_path / "method_comparison.md").read_text()
    assert md.count("| a/8 |") == 4 + 4 * 3          # accuracy rows + probe rows
    data = json.loads((tmp_path / "method_comparison.json").read_text())
    assert len(data["runs"]) == 4 and data["versions"]["numpy"]


def test_probe_metrics_on_a_synthetic_signal():
    t = np.linspace(0.0, 0.4, 4001)
    T = t * mc.TSCALE
    p = np.where(T >= 3.0, 1000.0, 0.0)
    t_spike = 3.1 / mc.TSCALE
    p[np.abs(t - t_spike) < 0.5e-3] = 20000.0          # a 1 ms spike
    m = mc.probe_metrics(t, p, T[-1])
    assert m["T_impact"] == pytest.approx(3.0, abs=2e-3)
    assert m["p_impact_peak"] == 20000.0 and m["T_impact_peak"] == pytest.approx(3.1, abs=0.01)
    # the 5 ms mean spreads the 1 ms spike: 1000 + 19000 * 1/5
    assert m["p_impact_peak_smoothed"] == pytest.approx(1000 + 19000 * 1.0 / 5.0, rel=0.05)
    assert m["p_mean_late"] == pytest.approx(1000.0, rel=1e-3)
    assert m["p_min"] == 0.0


@pytest.mark.slow
def test_default_comparison_a20():
    # the default comparison (a/20 to T = 3.5); about 1 min
    res = _by_label(mc.run((20,)))
    for r in res.values():
        assert r["front_max_lead"] <= 0.45 and r["front_max_trail"] <= 0.1, r["label"]
        # the front reaches the far wall (Z = 4) and the lowest probe gets wet
        assert np.isfinite(r["probes"]["0.01"]["T_impact"])
        assert 2.8 < r["probes"]["0.01"]["T_impact"] < 3.4
    for wall in mc.SPH_WALLS:
        assert res[f"SPH {wall}"]["mass_rel_change_max"] <= 1e-12
