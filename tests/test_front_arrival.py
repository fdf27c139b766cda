"""verification/front_arrival.py: the body front's arrival at the far wall against the first rise."""
import numpy as np

from _scripts import load

fa = load("verification/front_arrival.py")


def test_no_front_outruns_ritter_and_nothing_arrives_before_it():
    # Ritter's dam-break front moves at 2 sqrt(gH): Z = x/H <= 2 + 2T for a column 2H long, and
    # reaches the far wall (Z = 1.61/0.3) at T = 1.68; neither the body nor the probe can be
    # earlier, and both arrive within the run to T = 2.8
    r = fa.run_front(10, "default")
    T, Z = (np.asarray(r["series"][k]) for k in ("T", "Z"))
    s = r["summary"]
    assert T[-1] >= fa.T_END - 1e-9
    assert np.all(Z <= 2.0 + 2.0 * T + 1e-9)
    ritter = (fa.L_TANK / fa.H_LOB - 2.0) / 2.0
    assert ritter < s["arrival"] < fa.T_END and ritter < s["first_rise"] < fa.T_END


def test_the_last_variant_is_the_default_scheme():
    # the variant that undoes the friction scheme's four changes and its wall function must be
    # the default scheme exactly, so that its row is the default's
    from mfem_py.flow import FlowConfig
    from mfem_py.schemes import SCHEMES, split_options
    name = "slip walls, none of the four (the default scheme)"
    case_kw, flow_kw = split_options({**SCHEMES["friction"], **fa.VARIANTS[name]})
    assert case_kw == {"wall": "slip"}
    assert FlowConfig(h=0.01, **flow_kw) == FlowConfig(h=0.01)
