"""The surge front's arrival at the far wall against the first rise of sensor 1 (Lobovský).

The first rise (sensor 1 above 0.5 ρgH) is an item of the impact verification
(``impact.py``); whether it measures the body of the flow or a few nodes ahead
of it is what this script separates. Per scheme and level, to T = 2.8:

* the front ``Z = x/H`` of the main connected body (:class:`mfem_py.cases.Front`:
  detached nodes do not count) at T = 1, 2 and 2.2;
* the body's arrival: the first T at which that front lies within one ``h``
  of the far wall (``Z >= (1.61 - h)/H``);
* the first rise of the raw probe, and the lead ``arrival - rise`` (a
  positive lead means the pressure rose before the body arrived);
* the most fluid nodes ahead of the body's front at once before the body arrives;
* the largest fluid node count over its start (insertion).

With ``--variants`` it runs, at the first level, the friction scheme with one
option changed at a time (:data:`VARIANTS`) instead.

Usage::

    python verification/front_arrival.py [--levels 20 30 45] [--schemes default friction sheet]
                                         [--variants] [--out DIR]

Writes ``front_arrival.md``, ``front_arrival.json`` and ``front_arrival.png`` into ``--out``
(``front_arrival_variants.*`` with ``--variants``).
"""
from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from mfem_py.cases import lobovsky
from mfem_py.data import load_lobovsky_pressure
from mfem_py.driver import run
from mfem_py.io import atomic_write_text, write_json
from mfem_py.reference import first_rise
from mfem_py.schemes import SCHEMES, scheme_options, split_options

logger = logging.getLogger("verification.front_arrival")

G, RHO, H_LOB, L_TANK = 9.81, 1000.0, 0.3, 1.61
T_END = 2.8
Z_TIMES = (1.0, 2.0, 2.2)

_SLIP = {"wall": "slip"}
#: Options changed on the friction scheme, one row each (``--variants``).
VARIANTS = {
    "(as it is)": {},
    "no dense-node merge": {"dense_beta": None},
    "no spacing floor": {"spread_gamma": None},
    "volume relaxation 0.1": {"volume_relax": 0.1},
    "insertion threshold 0.8 h^2": {"insert_omega": 0.8},
    "insertion threshold 0.7 h^2": {"insert_omega": 0.7},
    "Courant number 0.125": {"cfl": 0.125},
    "slip walls": _SLIP,
    "slip walls, no merge": {**_SLIP, "dense_beta": None},
    "slip walls, no floor": {**_SLIP, "spread_gamma": None},
    "slip walls, relaxation 0.1": {**_SLIP, "volume_relax": 0.1},
    "slip walls, none of the four (the default scheme)": {
        **_SLIP, "dense_beta": None, "spread_gamma": None, "volume_relax": 0.1,
        "drop_film": False},
}


class Ahead:
    """Driver callback: the fluid nodes beyond the main body's front, every step."""

    def __init__(self):
        self.count = []

    def __call__(self, sim, row):
        x = sim.fluid_points()[:, 0]
        self.count.append(int(np.sum(x > row["Z"] * H_LOB + 1e-9)))


def run_front(n, scheme, changes=None):
    """One Lobovský run at H/n with ``scheme`` (its options updated by ``changes``) to
    T = 2.8; returns its series and figures."""
    case_kw, flow_kw = scheme_options(scheme)
    case_changes, flow_changes = split_options(changes or {})
    case_kw.update(case_changes)
    flow_kw.update(flow_changes)
    case = lobovsky(n, T_end=T_END, **case_kw)
    ahead, c0 = Ahead(), time.process_time()
    res = run(case, "mfem", callback=ahead, **flow_kw)
    T, Z, nf = (np.asarray(res.series[k], float) for k in ("T", "Z", "n_fluid"))
    Tp = np.asarray(res.probes["t"], float) * case.probes[0].factor
    P = np.asarray(res.probes["p_sensor1"], float) / (RHO * G * H_LOB)
    # the body's arrival is the first T its front passes (L - h)/H, the same rule as a rise
    arrival = first_rise(T, Z, level=(L_TANK - case.h) / H_LOB)
    rise = first_rise(Tp, P)
    before = T < np.nan_to_num(arrival, nan=np.inf)
    return {"series": {"T": T.tolist(), "Z": Z.tolist()},
            "summary": {"scheme": scheme, "resolution": n, "h": case.h,
                        "Z_at": {f"{t:g}": float(np.interp(t, T, Z)) for t in Z_TIMES},
                        "arrival": arrival, "first_rise": rise, "lead": arrival - rise,
                        "most_ahead": int(np.max(np.asarray(ahead.count)[before], initial=0)),
                        "nodes_max_pct": float(100 * (nf.max() / nf[0] - 1)),
                        "cpu_s": time.process_time() - c0}}


def markdown(results, rise_exp):
    """The table of the runs (named by their keys), with the experiment's first rise."""
    zs = " | ".join(f"Z at T = {t:g}" for t in Z_TIMES)
    L = [f"Experiment (Lobovský et al. 2014, sensor 1): first rise T = {rise_exp:.3f}.", "",
         f"| run | {zs} | body arrival | first rise | lead | most nodes ahead "
         "| fluid nodes, most (%) | CPU s |",
         "|---" * (len(Z_TIMES) + 7) + "|"]
    for name, r in results.items():
        s = r["summary"]
        L.append(f"| {name} | "
                 + " | ".join(f"{s['Z_at'][f'{t:g}']:.3f}" for t in Z_TIMES)
                 + f" | {s['arrival']:.3f} | {s['first_rise']:.3f} | {s['lead']:+.3f} | "
                   f"{s['most_ahead']} | {s['nodes_max_pct']:+.1f} | {s['cpu_s']:.0f} |")
    return "\n".join(L) + "\n"


def plot(results, rise_exp, path):
    """Body front against T per scheme (one panel each), the experiment's rise marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    schemes = sorted({r["summary"]["scheme"] for r in results.values()}, key=list(SCHEMES).index)
    fig, axes = plt.subplots(1, len(schemes), figsize=(4.2 * len(schemes), 3.6), sharey=True,
                             squeeze=False)
    for ax, scheme in zip(axes[0], schemes):
        for r in results.values():
            s = r["summary"]
            if s["scheme"] == scheme:
                ax.plot(r["series"]["T"], r["series"]["Z"], lw=1, label=f"H/{s['resolution']}")
        ax.axhline(L_TANK / H_LOB, color="k", lw=0.8)
        ax.axvline(rise_exp, color="k", ls="--", lw=0.8, label="experiment's first rise")
        ax.set(title=scheme, xlabel="T = t sqrt(g/H)", xlim=(1.5, T_END), ylim=(3.5, 5.5))
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("body front x / H")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description="Front arrival against the first rise")
    ap.add_argument("--levels", type=int, nargs="+", default=[20, 30, 45])
    ap.add_argument("--schemes", nargs="+", choices=list(SCHEMES),
                    default=["default", "friction", "sheet"])
    ap.add_argument("--variants", action="store_true",
                    help="the friction scheme's variants (VARIANTS) at the first level")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    Te, Pe, _ = load_lobovsky_pressure()
    rise_exp = first_rise(Te, Pe)
    if args.variants:
        n, stem = args.levels[0], "front_arrival_variants"
        todo = {f"friction at H/{n}, {k}": (n, "friction", c) for k, c in VARIANTS.items()}
    else:
        stem = "front_arrival"
        todo = {f"{s}, H/{n}": (n, s, None) for s in args.schemes for n in args.levels}
    results = {}
    for name, (n, scheme, changes) in todo.items():
        results[name] = r = run_front(n, scheme, changes)
        logger.info("%s: %s", name, r["summary"])
    write_json(out / f"{stem}.json",
               {"first_rise_exp": rise_exp, "runs": {k: r["summary"] for k, r in results.items()}})
    atomic_write_text(out / f"{stem}.md", markdown(results, rise_exp))
    if not args.variants:
        plot(results, rise_exp, out / f"{stem}.png")
    print(markdown(results, rise_exp))


if __name__ == "__main__":
    main()
