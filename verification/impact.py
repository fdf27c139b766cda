"""Through the impact: volume, node distribution and wall pressure to T = 8.

Two cases, run with the default scheme (and, for the remedy table, each row
of :data:`REMEDIES`):

* **Lobovský et al. (2014)** (:func:`mfem_py.cases.lobovsky`), H = 0.3 m:
  column 0.6 m x 0.3 m at the left wall of a tank 1.61 m long with walls
  0.6 m high, to T = t sqrt(g/H) = 8, at about H/20, H/30, H/45. Sensor 1 (far
  wall, 3 mm above the floor) is the raw wall probe (the far wall's nodes'
  pressures interpolated along the wall); water levels H1 (x = 0.300 m) and
  H3 (x = 1.114 m) are the free surface's highest crossing of the gauge, in
  the fluid connected to the floor.
* **Koshizuka & Oka** dam break (:func:`mfem_py.cases.dam_break`): column
  a = 0.146 m x 2a in a tank 4a wide with walls 4a high, to
  T = t sqrt(2g/a) = 12, at a/20 and a/40.

Per run: the largest |ΔV| over the run (V = alpha-shape measure + the
isolated nodes' m/ρ, against V₀ at t = 0), the mass change, the fluid node
count's range, closest pairs (min and 1st percentile of the
nearest-neighbour distance, the closest fluid node to a wall, in h), halved
steps, the largest fluid speed over sqrt(2 g H₀), nodes lost, the largest
KE + PE over E₀ and the largest KE + PE + viscous dissipation over E₀; for
Lobovský the first rise (p > 0.5 ρgH), the sensor-1 medians over the windows
against the experiment, the RMS of H1/H3 for T <= 6 and the pressure noise
RMS(raw − centred ΔT = 0.05 mean) over T in [2.5, 6], for SPH at matched
spacing too.

Usage::

    python verification/impact.py [--quick] [--remedies] [--levels 20 30 45] [--ko 20 40]
                                  [--before 20] [--friction] [--friction-option KEY=VALUE]
                                  [--cfl C] [--sph] [--out DIR] [--tables-from JSON]

Writes ``impact.md``, ``impact.json``, ``impact.png`` and snapshots into ``--out``.
"""
from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from mfem_py.cases import dam_break, lobovsky
from mfem_py.data import load_lobovsky_level, load_lobovsky_pressure
from mfem_py.driver import run
from mfem_py.schemes import SCHEMES, scheme_options, split_options
from mfem_py.io import atomic_write_text, write_json
from mfem_py.reference import LOBOVSKY_WINDOWS, first_rise, window_medians

logger = logging.getLogger("verification.impact")

G, RHO, H_LOB = 9.81, 1000.0, 0.3

#: The scheme options that the old treatment (the row "none") lacks.
OFF = {"wall_clearance": None, "merge_gamma": None, "shift": None, "volume_correction": None,
       "volume_relax": None}

#: One row per remedy of the study (Lobovský, h = H/30), cumulative where named so.
REMEDIES = {
    "none (wall step undone, insertion 1.0)": OFF,
    "wall keep-out 0.25 h": {**OFF, "wall_clearance": 0.25},
    "keep-out + merge pairs < 0.4 h": {**OFF, "wall_clearance": 0.25, "merge_gamma": 0.4},
    "wall removal < 0.2 h + merge 0.4 h": {**OFF, "wall_gamma": 0.2, "merge_gamma": 0.4},
    "keep-out + merge + local h (alpha)": {**OFF, "wall_clearance": 0.25, "merge_gamma": 0.4,
                                           "local_h": True},
    "keep-out + merge + shifting 0.04": {**OFF, "wall_clearance": 0.25, "merge_gamma": 0.4,
                                         "shift": 0.04},
    "keep-out + merge + shifting + volume correction": {
        **OFF, "wall_clearance": 0.25, "merge_gamma": 0.4, "shift": 0.04,
        "volume_correction": 1.0},
    "default: the above + volume relaxation 0.1": {},
    "default + log-law wall function (wall='wallfunction')": {"wall": "wallfunction"},
    "default + dense-node merge (dense_beta 0.5)": {"dense_beta": 0.5},
    "default + spacing floor (spread_gamma 0.5)": {"spread_gamma": 0.5},
    "friction scheme": SCHEMES["friction"],
    "friction + Delaunay refinement (insert_radius 1.0)": {**SCHEMES["friction"],
                                                           "insert_radius": 1.0},
    "friction + level-set filter (levelset_band 0.5)": {**SCHEMES["friction"],
                                                        "levelset_band": 0.5},
    "friction + sheet limit 2 + separation 1.25": {**SCHEMES["friction"], "sheet_pressure": 2.0,
                                                   "wall_separation": 1.25},
    "friction + sheet limit + separation + insertion away from the surface": {
        **SCHEMES["sheet"], "wall_separation": 1.25},
    "friction + sheet limit + separation 4 h + insertion away from the surface": SCHEMES["sheet"],
}

#: Snapshot times (T) of the Lobovský runs: impact, run-up, plunging jet, re-entry.
SNAPSHOTS = (2.6, 3.5, 4.5, 5.5, 6.0, 7.0)


def centred_noise(T, P, width=0.05, window=(2.5, 6.0)):
    """RMS of ``P`` minus its centred running mean over ``width`` in T, within ``window``."""
    order = np.argsort(T)
    T, P = np.asarray(T, float)[order], np.asarray(P, float)[order]
    c = np.r_[0.0, np.cumsum(P)]
    lo = np.searchsorted(T, T - width / 2)
    hi = np.searchsorted(T, T + width / 2, side="right")
    mean = (c[hi] - c[lo]) / np.maximum(hi - lo, 1)
    sel = (T >= window[0]) & (T <= window[1])
    return float(np.sqrt(np.mean((P - mean)[sel] ** 2))) if sel.any() else float("nan")


class Snapshots:
    """A driver callback keeping the fluid state at the given T (the plunging jet)."""

    def __init__(self, tscale, times):
        self.tscale, self.todo, self.taken = tscale, sorted(times), {}

    def __call__(self, sim, row):
        T = sim.t * self.tscale
        while self.todo and T >= self.todo[0] - 1e-9:
            f = sim.frame()
            self.taken[self.todo.pop(0)] = {k: (None if f[k] is None else np.array(f[k]))
                                            for k in ("points", "pressure", "fluid", "edges")}


def run_one(case, method="mfem", snapshots=(), **options):
    """Run a case; returns ``{"summary", "series", "probes", "snapshots"}``."""
    tscale = case.probes[0].factor
    snap = Snapshots(tscale, snapshots)
    c0, error = time.process_time(), None
    try:
        res = run(case, method, callback=snap, **options)
    except Exception as err:  # a failed run is a result: report it, run the other rows
        logger.exception("%s: %s", case.name, err)
        return {"summary": {"error": str(err)}, "series": {}, "probes": {}, "snapshots": {}}
    a = {k: np.asarray(v, float) for k, v in res.series.items()}
    H0 = case.geometry["column_height"]
    out = summarize(a, res, H0)
    out.update(case=case.name, h=case.h, method=method, cpu_s=time.process_time() - c0,
               error=error, steps=res.summary["steps"])
    if case.name == "lobovsky":
        out.update(lobovsky_figures(a, res.probes, tscale))
    return {"summary": out, "series": a, "probes": res.probes, "snapshots": snap.taken}


def summarize(a, res, H0):
    """The issue's figures of one run (see the module docstring)."""
    E = a["kinetic_energy"] + a["potential_energy"]
    E0 = res.summary.get("E0") or E[0]
    out = {"T_reached": float(a["T"][-1]),
           "dV_max_pct": float(np.abs(a["volume_change_pct"]).max()),
           "dV_end_pct": float(a["volume_change_pct"][-1]),
           "mass_change_max_pct": float(np.abs(a["mass_change_pct"]).max()),
           "n_fluid_range_pct": [float(100 * (a["n_fluid"].min() / a["n_fluid"][0] - 1)),
                                 float(100 * (a["n_fluid"].max() / a["n_fluid"][0] - 1))],
           "nn_min": float(a["nn_min"].min()), "nn_p1_min": float(a["nn_p1"].min()),
           "wall_min": float(a["wall_min"].min()),
           "vmax_ratio": float(a["max_speed"].max() / np.sqrt(2 * G * H0)),
           "nodes_lost": int(res.summary.get("removed_nodes", 0))}
    if "halvings" in a:
        out["halved_pct"] = float(100 * np.mean(a["halvings"] > 0))
        out["energy_max_rel"] = float(E.max() / E0 - 1)
        out["remainder_max_rel"] = float((E + a["dissipation"]).max() / E0 - 1)
    if "correction_energy" in a:  # the position-only operations' share of the budget
        j = int(np.argmax(E))
        out["energy_at_max"] = {"T": float(a["T"][j]), "correction": float(
            a["correction_energy"][j] / E0), "management": float(a["management_energy"][j] / E0)}
        out["correction_energy_end_rel"] = float(a["correction_energy"][-1] / E0)
        out["management_energy_end_rel"] = float(a["management_energy"][-1] / E0)
    return out


def lobovsky_figures(a, probes, tscale):
    """First rise, sensor-1 medians, level RMS and pressure noise (with the experiment's)."""
    Te, Pe, _ = load_lobovsky_pressure()
    T = np.asarray(probes["t"], float) * tscale
    P = np.asarray(probes["p_sensor1"], float) / (RHO * G * H_LOB)
    out = {"first_rise": first_rise(T, P), "first_rise_exp": first_rise(Te, Pe),
           "sensor_medians": window_medians(T, P),
           "sensor_medians_exp": window_medians(Te, Pe),
           "pressure_noise": centred_noise(T, P), "pressure_noise_exp": centred_noise(Te, Pe)}
    for g in ("H1", "H3"):
        if g in a:
            Tl, W = load_lobovsky_level(g)
            sel = (Tl > 0) & (Tl <= min(6.0, a["T"][-1]))
            out[f"rms_{g}"] = float(np.sqrt(np.mean((np.interp(Tl[sel], a["T"], a[g])
                                                     - W[sel]) ** 2)))
    return out


def _row(name, s):
    if s.get("error") and "T_reached" not in s:
        return f"| {name} | failed: {s['error'][:60]} |" + " |" * 12
    f = lambda k, fmt: format(s[k], fmt) if k in s else "–"  # noqa: E731
    return (f"| {name} | {s['case']} | {s['method']} | {s['h']:g} | {s['T_reached']:.2f} | "
            f"{s['dV_max_pct']:.2f} | {s['mass_change_max_pct']:.2g} | "
            f"{s['n_fluid_range_pct'][0]:+.1f} / {s['n_fluid_range_pct'][1]:+.1f} | "
            f"{s['nn_min']:.3f} / {s['nn_p1_min']:.3f} | {s['wall_min']:.3f} | "
            f"{f('halved_pct', '.2f')} | {s['vmax_ratio']:.2f} | {s['nodes_lost']} | "
            f"{f('energy_max_rel', '+.3f')} | {s['cpu_s']:.0f} |")


def markdown(results):
    """Markdown tables of the runs."""
    L = ["| run | case | method | h (m) | T | max abs dV % | mass % | nodes % | NN min / p1 (h) "
         "| wall min (h) | halved % | vmax / sqrt(2gH0) | lost | KE+PE max / E0 - 1 | CPU s |",
         "|---" * 15 + "|"]
    L += [_row(name, r["summary"]) for name, r in results.items()]
    lob = {k: r for k, r in results.items() if r["summary"].get("case") == "lobovsky"
           and "first_rise" in r["summary"]}
    if lob:
        exp = next(iter(lob.values()))["summary"]
        head = " | ".join(f"[{a:g}, {b:g}]" for a, b in LOBOVSKY_WINDOWS)
        L += ["", f"| run | first rise | {head} | H1 RMS | H3 RMS | noise |",
              "|---" * (len(LOBOVSKY_WINDOWS) + 5) + "|",
              f"| experiment | {exp['first_rise_exp']:.3f} | "
              + " | ".join(f"{m:.2f}" for m in exp["sensor_medians_exp"])
              + f" | | | {exp['pressure_noise_exp']:.4f} |"]
        for name, r in lob.items():
            s = r["summary"]
            L.append(f"| {name} | {s['first_rise']:.3f} | "
                     + " | ".join(f"{m:.2f}" for m in s["sensor_medians"])
                     + f" | {s.get('rms_H1', float('nan')):.3f} | "
                       f"{s.get('rms_H3', float('nan')):.3f} | {s['pressure_noise']:.3f} |")
    L += _energy_table(results)
    return "\n".join(L) + "\n"


def _energy_table(results):
    """Where KE + PE peaks and the shares of the position-only operations there (E0)."""
    rows = [(n, r["summary"]) for n, r in results.items() if "energy_at_max" in r["summary"]]
    if not rows:
        return []
    L = ["", "| run | KE+PE max / E0 - 1 | at T | PE added by the volume correction | "
         "node management | the rest (time integration) | correction / management at the end |",
         "|---" * 7 + "|"]
    for name, s in rows:
        m = s["energy_at_max"]
        rest = s["energy_max_rel"] - m["correction"] - m["management"]
        L.append(f"| {name} | {s['energy_max_rel']:+.3f} | {m['T']:.2f} | {m['correction']:+.3f} "
                 f"| {m['management']:+.3f} | {rest:+.3f} | {s['correction_energy_end_rel']:+.3f}"
                 f" / {s['management_energy_end_rel']:+.3f} |")
    return L


def plots(results, out):
    """Sensor 1 and water levels against the experiment, ΔV(t), NN distances, energy budget."""
    from matplotlib.figure import Figure

    from mfem_py.plot import save_figure
    fig = Figure(figsize=(12, 10))
    ax = fig.subplots(3, 2)
    Te, Pe, _ = load_lobovsky_pressure()
    ax[0, 0].plot(Te, Pe, "k-", lw=0.6, label="Lobovský et al. 2014")
    for g in ("H1", "H3"):
        Tl, W = load_lobovsky_level(g)
        ax[0, 1].plot(Tl, W, "k--" if g == "H3" else "k-", lw=0.8, label=f"{g} experiment")
    for name, r in results.items():
        a, s = r["series"], r["summary"]
        if not a:
            continue
        lab = f"{name}"
        if s["case"] == "lobovsky":
            pt = np.asarray(r["probes"]["t"]) * np.sqrt(G / H_LOB)
            ax[0, 0].plot(pt, np.asarray(r["probes"]["p_sensor1"]) / (RHO * G * H_LOB), lw=0.6,
                          label=lab)
            for g in ("H1", "H3"):
                ax[0, 1].plot(a["T"], a[g], lw=0.8, label=f"{g} {lab}")
        ax[1, 0].plot(a["T"], a["volume_change_pct"], lw=0.8, label=lab)
        ax[1, 1].plot(a["T"], a["nn_p1"], lw=0.8, label=f"1st percentile, {lab}")
        ax[1, 1].plot(a["T"], a["nn_min"], lw=0.5, ls=":", label=f"min, {lab}")
        if "dissipation" in a and not name.startswith("none"):
            E = a["kinetic_energy"] + a["potential_energy"]
            ax[2, 0].plot(a["T"], E / E[0], lw=0.8, label=f"KE+PE {lab}")
            ax[2, 0].plot(a["T"], (E + a["dissipation"]) / E[0], lw=0.8, ls="--",
                          label=f"+ viscous dissipation {lab}")
        ax[2, 1].plot(a["T"], 100 * (a["n_fluid"] / a["n_fluid"][0] - 1), lw=0.8, label=lab)
    for axx, title in ((ax[0, 0], "sensor 1, p / ρgH"), (ax[0, 1], "water level / H"),
                       (ax[1, 0], "ΔV % (domain + isolated m/ρ)"),
                       (ax[1, 1], "nearest-neighbour distance / h (1st percentile, min)"),
                       (ax[2, 0], "energy / E0 (the remainder: 1 − dashed)"),
                       (ax[2, 1], "fluid node count change %")):
        axx.set_title(title, fontsize=9)
        axx.set_xlabel("T")
        axx.legend(fontsize=6)
    ax[0, 0].set_xlim(2.0, 8.0)
    ax[0, 0].set_ylim(-1.0, 4.0)  # the plateau against the experiment; raw impact spikes clipped
    fig.tight_layout()
    save_figure(fig, out / "impact.png", dpi=90)


def plot_energy_budget(results, out):
    """One panel per run: KE + PE over E0 and its parts that no force does (impact_energy.png).

    The parts: the PE the volume correction added, the KE + PE node management
    changed, the viscous dissipation, and the rest (the time integration's).
    """
    from matplotlib.figure import Figure

    from mfem_py.plot import save_figure
    runs = [(n, r["series"]) for n, r in results.items()
            if r["series"] and "correction_energy" in r["series"]]
    if not runs:
        return
    fig = Figure(figsize=(4.2 * len(runs), 3.4))
    axes = np.atleast_1d(fig.subplots(1, len(runs), sharey=True))
    for ax, (name, a) in zip(axes, runs):
        E = a["kinetic_energy"] + a["potential_energy"]
        E0 = E[0]
        corr, mgmt = a["correction_energy"] / E0, a["management_energy"] / E0
        diss = a["dissipation"] / E0
        ax.plot(a["T"], E / E0 - 1, "k-", lw=1.0, label="KE + PE − E0")
        ax.plot(a["T"], corr, lw=0.8, label="PE added by the volume correction")
        ax.plot(a["T"], mgmt, lw=0.8, label="node management (KE + PE)")
        ax.plot(a["T"], -diss, lw=0.8, label="− viscous dissipation")
        ax.plot(a["T"], E / E0 - 1 - corr - mgmt + diss, lw=0.8, ls="--",
                label="the rest (time integration)")
        ax.axhline(0.01, color="r", lw=0.5, ls=":")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("T")
    axes[0].set_ylabel("energy / E0")
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    save_figure(fig, out / "impact_energy.png", dpi=90)


def plot_snapshots(result, path, W=1.61, top=0.6):
    """Fluid nodes coloured by p/ρgH with the free surface, one panel per snapshot time."""
    from matplotlib.figure import Figure

    from mfem_py.plot import save_figure
    snaps = result["snapshots"]
    if not snaps:
        return
    fig = Figure(figsize=(9, 2.4 * len(snaps)))
    axs = fig.subplots(len(snaps), 1, squeeze=False)
    for ax, (T, sn) in zip(axs[:, 0], sorted(snaps.items())):
        x, fl = sn["points"], sn["fluid"]
        ax.scatter(x[fl, 0], x[fl, 1], c=sn["pressure"][fl] / (RHO * G * H_LOB), s=2, vmin=0,
                   vmax=1.5, cmap="viridis")
        if sn["edges"] is not None:
            seg = x[sn["edges"]]
            ax.plot(seg[:, :, 0].T, seg[:, :, 1].T, "k-", lw=0.4)
        ax.plot([0, 0, W, W], [top, 0, 0, top], "k-", lw=1.0)
        ax.set_aspect("equal")
        ax.set_title(f"T = {T:g}", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)


def _runs(args):
    T_end = 4.0 if args.quick else 8.0
    runs = {}
    if args.remedies:
        for name, opts in REMEDIES.items():
            case_kw, flow_kw = split_options(opts)
            runs[name] = (lobovsky(30, T_end=T_end, **case_kw), "mfem", flow_kw)
    for n in args.levels:
        runs[f"MFEM, H/{n}"] = (lobovsky(n, T_end=T_end), "mfem", {})
    if args.friction:
        case_kw, flow_kw = scheme_options("friction")
        flow_kw.update(args.friction_option)
        for n in args.levels:
            runs[f"MFEM friction, H/{n}"] = (lobovsky(n, T_end=T_end, **case_kw),
                                            "mfem", flow_kw)
        for n in ([] if args.quick else args.ko):
            runs[f"MFEM friction, K&O a/{n}"] = (dam_break(n, T_end=12.0, **case_kw),
                                                "mfem", flow_kw)
    if args.sph and args.levels:
        runs[f"SPH fixed walls, H/{args.levels[0]}"] = (lobovsky(args.levels[0], T_end=6.0),
                                                       "sph", {"sample_dt": 1e-3})
    for n in ([] if args.quick else args.ko):
        if n in args.before:
            runs[f"none, K&O a/{n}"] = (dam_break(n, T_end=12.0), "mfem", OFF)
        runs[f"MFEM, K&O a/{n}"] = (dam_break(n, T_end=12.0), "mfem", {})
    return runs


def _option(text):
    """``"key=value"`` -> ``(key, value)``, the value a number, a bool or None."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    words = {"true": True, "false": False, "none": None}
    if value.lower() in words:
        return key, words[value.lower()]
    try:
        return key, float(value)
    except ValueError:
        return key, value


def main(argv=None):
    ap = argparse.ArgumentParser(description="Impact and sloshing verification")
    ap.add_argument("--quick", action="store_true", help="Lobovský to T = 4 only")
    ap.add_argument("--remedies", action="store_true", help="the remedy table at H/30")
    ap.add_argument("--levels", type=int, nargs="*", default=[20, 30, 45],
                    help="Lobovský resolutions H/n (none: skip)")
    ap.add_argument("--ko", type=int, nargs="*", default=[20, 40],
                    help="Koshizuka & Oka resolutions a/n (none: skip)")
    ap.add_argument("--before", type=int, nargs="*", default=[20],
                    help="K&O resolutions that also run the scheme before (all remedies off)")
    ap.add_argument("--friction", action="store_true",
                    help="also run the scheme for impact flows (mfem_py.SCHEMES['friction']: "
                         "wall function, dense-node merge, spacing floor) at the same levels")
    ap.add_argument("--friction-option", metavar="KEY=VALUE", type=_option, action="append",
                    default=[], help="a FlowConfig option added to the friction rows, e.g. "
                    "sheet_suction=2 (numbers, true/false, none); repeatable")
    ap.add_argument("--cfl", type=float, default=None, help="Courant number of every MFEM row")
    ap.add_argument("--sph", action="store_true", help="SPH at the first Lobovský resolution")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"))
    ap.add_argument("--tables-from", metavar="JSON",
                    help="only rewrite impact.md from the summaries of an impact.json")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.tables_from:
        import json
        summaries = json.loads(Path(args.tables_from).read_text())
        atomic_write_text(Path(args.out) / "impact.md",
                          markdown({k: {"summary": v} for k, v in summaries.items()}))
        return summaries
    logging.getLogger("mfem_py").setLevel(logging.ERROR)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, (case, method, opts) in _runs(args).items():
        if args.cfl is not None and method == "mfem":
            opts = {**opts, "cfl": args.cfl}
        logger.info("running %s", name)
        snaps = SNAPSHOTS if name.startswith(("MFEM, H/", "MFEM friction, H/")) else ()
        T_end = case.t_end * case.probes[0].factor
        results[name] = run_one(case, method, [t for t in snaps if t <= T_end], **opts)
        logger.info("%s: %s", name, results[name]["summary"])
        # tables and plots after every run: an interrupted sweep keeps what it has
        atomic_write_text(out / "impact.md", markdown(results))
        write_json(out / "impact.json", {k: r["summary"] for k, r in results.items()})
        plots({k: r for k, r in results.items() if k not in REMEDIES}, out)
        plot_energy_budget({k: r for k, r in results.items() if k.startswith("MFEM")}, out)
        if results[name]["snapshots"]:
            tag = name.split(", ")[-1].replace("/", "")
            tag += "_friction" if "friction" in name else ""
            plot_snapshots(results[name], out / f"impact_snapshots_{tag}.png")
    logger.info("written %s", out / "impact.md")
    return results


if __name__ == "__main__":
    main()
