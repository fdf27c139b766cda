"""2-D dam break against Martin & Moyce (1952): resolution study.

Koshizuka & Oka geometry (column a = 0.146 m wide, 2a high, tank 4a wide),
run until the front reaches the far wall (T = t sqrt(2g/a) = 3) at node
spacings a/10, a/20, a/40 with free-slip walls (the default scheme), and
with no-slip walls in their own columns. Time is not shifted: the
experiment's gate takes time to lift, so a converged inviscid solver leads
the measured front.

Reported per level: front deviation from Martin & Moyce Table 2 (largest
lead, largest trail and RMS of Z_sim − Z_exp at the data points with
0 < T <= 3), residual-height deviation from Table 6, alpha-shape volume
change at T = 3, steps, wall and CPU time; and the convergence of the front
between the two finest levels at the Table-2 times.

Usage::

    python verification/dam_break.py [--quick] [--out DIR]

Writes ``dam_break.md``, ``.json``, ``.png``.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

from mfem_py.solvers import default_pressure_solver

from mfem_py.dambreak import run_dam_break
from mfem_py.data import load_koshizuka_oka_front, load_martin_moyce_front, \
    load_martin_moyce_height

logger = logging.getLogger("verification.dam_break")

FULL = (10, 20, 40)
QUICK = (8, 12)

#: Scheme study at one resolution: the evidence for the defaults (README).
SCHEMES = {
    "default (theta=1, stab=1, insert 1.0)": {},
    "theta=1, no stabilisation": {"stabilization": 0.0},
    "theta=0.5, no stabilisation": {"theta": 0.5, "stabilization": 0.0},
    "theta=0 (non-incremental)": {"theta": 0.0, "stabilization": 0.0},
    "no node insertion": {"insert_omega": None},
    "cfl=0.5": {"cfl": 0.5},
    "floor film solved for (floor_film=None)": {"floor_film": None},
    "floor film p = 0 (floor_film='zero')": {"floor_film": "zero"},
}


#: Perturbations of the finest slip level that change nothing but round-off-level
#: detail (the CG tolerance around its default 1e-6, the Delaunay library): their
#: spread is the uncertainty of one run.
ENSEMBLE = {
    "default": {},
    "rtol 2e-6": {"pressure_solver": default_pressure_solver(2, rtol=2e-6)},
    "rtol 5e-7": {"pressure_solver": default_pressure_solver(2, rtol=5e-7)},
    "rtol 3e-7": {"pressure_solver": default_pressure_solver(2, rtol=3e-7)},
    "rtol 1e-7": {"pressure_solver": default_pressure_solver(2, rtol=1e-7)},
    "Qhull": {"delaunay": "qhull"},
    "Qhull, rtol 5e-7": {"delaunay": "qhull",
                         "pressure_solver": default_pressure_solver(2, rtol=5e-7)},
}


def run(resolutions=FULL, noslip=True, T_end=3.0, out=None, scheme_resolution=None,
        ensemble=None, extra_levels=(), **solver_options):
    """Run every level (slip, and no-slip if asked); return the results dict.

    ``ensemble``: a dict name -> solver options (e.g. :data:`ENSEMBLE`) run at
    the finest level with slip walls, to measure the run-to-run spread.
    ``extra_levels``: finer resolutions run with slip walls only after the
    others and reported on their own (the targets stay on ``resolutions``).
    """
    def level(res, wall):
        r = run_dam_break(None, resolution=res, T_end=T_end, wall=wall, **solver_options)
        s = r.summary
        logger.info("a/%d %-6s: %d steps, CPU %.1f s, lead %.3f trail %.3f rms %.3f, dV %.2f %%",
                    res, wall, s["steps"], s["cpu_s"], s["front_max_lead"],
                    s["front_max_trail"], s["front_rms"], s["volume_change_pct_end"])
        return {"resolution": res, "wall": wall, "h": r.params["h"],
                "n_fluid": r.params["n_fluid"], "summary": s,
                "T": r.series["T"], "Z": r.series["Z"], "tau": r.series["tau"],
                "H": r.series["H"], "volume_change_pct": r.series["volume_change_pct"]}

    levels = [level(res, wall) for res in resolutions
              for wall in (("slip", "noslip") if noslip else ("slip",))]
    slip = [lv for lv in levels if lv["wall"] == "slip"]
    extra = [level(res, "slip") for res in extra_levels]
    Te, _ = load_martin_moyce_front()
    Te = Te[(Te > 0) & (Te <= T_end)]

    def max_dz(fine_T, fine_Z, coarse):
        return float(np.max(np.abs(np.interp(Te, np.r_[0, fine_T], np.r_[1, fine_Z]) -
                                   np.interp(Te, np.r_[0, coarse["T"]], np.r_[1, coarse["Z"]]))))

    def pair(c, f):
        # tolerance max(0.05, 2 h_coarse / a), with h = a / resolution
        dz, tol = max_dz(f["T"], f["Z"], c), max(0.05, 2.0 / c["resolution"])
        return {"coarse": c["resolution"], "fine": f["resolution"], "max_dZ": dz,
                "tolerance": tol, "converged": bool(dz <= tol)}
    # the target: the two finest levels of ``resolutions``; and every consecutive pair
    conv = pair(slip[-2], slip[-1]) if len(slip) >= 2 else None
    chain = slip + extra
    pairs = [pair(c, f) for c, f in zip(chain[:-1], chain[1:])]
    schemes = []
    if scheme_resolution:
        from mfem_py.flow import FlowError
        for name, opts in SCHEMES.items():
            try:
                r = run_dam_break(None, resolution=scheme_resolution, T_end=T_end, **opts)
                s = dict(r.summary)
            except FlowError as err:
                s = {"error": str(err)}
            s.pop("timings", None)
            logger.info("scheme %-40s %s", name, {k: s.get(k) for k in
                        ("front_max_lead", "front_rms", "volume_change_pct_end", "steps", "cpu_s",
                         "error")})
            schemes.append({"name": name, "options": opts, "summary": s})
    members = []
    if ensemble:
        fine = max(resolutions)
        for name, opts in ensemble.items():
            if not opts and slip and slip[-1]["resolution"] == fine:
                s, T, Z = slip[-1]["summary"], slip[-1]["T"], slip[-1]["Z"]  # the finest level
            else:
                r = run_dam_break(None, resolution=fine, T_end=T_end, **{**solver_options, **opts})
                s, T, Z = r.summary, r.series["T"], r.series["Z"]
            # convergence measure against the default next-coarser level
            dz = max_dz(T, Z, slip[-2]) if len(slip) >= 2 else None
            logger.info("ensemble %-18s lead %.3f rms %.3f dV %.2f %%", name,
                        s["front_max_lead"], s["front_rms"], s["volume_change_pct_end"])
            members.append({"name": name, "options": opts, "max_dZ_vs_coarser": dz,
                            "summary": {k: v for k, v in s.items() if k != "timings"}})
    result = {"levels": levels, "convergence": conv, "T_end": T_end,
              "solver_options": solver_options, "schemes": schemes,
              "scheme_resolution": scheme_resolution, "ensemble": members,
              "extra_levels": extra, "level_pairs": pairs,
              "ensemble_resolution": max(resolutions) if members else None}
    if out is not None:
        write(result, Path(out))
    return result


def markdown(result):
    lines = ["# Dam break (2-D) vs Martin & Moyce (1952)", "",
             "Koshizuka & Oka geometry (a = 0.146 m, column 2a high, tank 4a wide), until T = 3. "
             "Front: largest x of the main connected fluid body; residual height: largest y of "
             "fluid nodes within 1.5 h of the left wall. Deviation = simulation − experiment at the "
             "Table-2 points 0 < T ≤ 3 (lead > 0: the simulation is ahead); no time shift. "
             "Volume = alpha-shape area, change measured against t = 0.", "",
             "| h | walls | fluid nodes | front max lead | front max trail | front RMS | "
             "height max dev | height RMS | ΔV at T=3 (%) | max abs ΔV (%) | steps | wall corr. | "
             "wall (s) | CPU (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for lv in result["levels"]:
        s = lv["summary"]
        lines.append(
            f"| a/{lv['resolution']} | {lv['wall']} | {lv['n_fluid']} | {s['front_max_lead']:+.3f} | "
            f"{s['front_max_trail']:.3f} | {s['front_rms']:.3f} | {s['height_max_dev']:.3f} | "
            f"{s['height_rms']:.3f} | {s['volume_change_pct_end']:+.2f} | "
            f"{s['max_abs_volume_change_pct']:.2f} | {s['steps']} | {s['wall_corrections']} | "
            f"{s['wall_s']:.1f} | {s['cpu_s']:.1f} |")
    c = result["convergence"]
    if c:
        lines += ["", f"Front convergence (slip), a/{c['coarse']} vs a/{c['fine']} at the Table-2 "
                      f"times: max |ΔZ| = {c['max_dZ']:.3f} (tolerance max(0.05, 2h_coarse/a) = "
                      f"{c['tolerance']:.3f}): {'converged' if c['converged'] else 'NOT converged'}."]
    if result.get("extra_levels"):
        lines += ["", "Finer level(s), slip walls, run after the others (not part of the targets):",
                  "", "| h | fluid nodes | front max lead | front max trail | front RMS | "
                  "ΔV at T=3 (%) | steps | wall corr. | CPU (s) |", "|---|---|---|---|---|---|---|---|---|"]
        for lv in result["extra_levels"]:
            s = lv["summary"]
            lines.append(f"| a/{lv['resolution']} | {lv['n_fluid']} | {s['front_max_lead']:+.3f} | "
                         f"{s['front_max_trail']:.3f} | {s['front_rms']:.3f} | "
                         f"{s['volume_change_pct_end']:+.2f} | {s['steps']} | "
                         f"{s['wall_corrections']} | {s['cpu_s']:.1f} |")
    if result.get("level_pairs"):
        lines += ["", "Max |ΔZ| between consecutive slip levels at the Table-2 times: " +
                  ", ".join(f"a/{p['coarse']}-a/{p['fine']} {p['max_dZ']:.3f} "
                            f"(tol. {p['tolerance']:.3f})" for p in result["level_pairs"]) + "."]
    if result.get("ensemble"):
        ens = result["ensemble"]
        leads = np.array([m["summary"]["front_max_lead"] for m in ens])
        lines += ["", f"## Run-to-run spread at h = a/{result['ensemble_resolution']} (slip walls)",
                  "", "The same case with perturbations that change only round-off-level detail "
                  "(CG tolerance around the default 1e-6, Delaunay library): node-level detail "
                  "(steps, wall corrections) differs, and the spread of the front is the "
                  "uncertainty of one run's numbers.", "",
                  "| run | front max lead | front max trail | front RMS | ΔV at T=3 (%) | steps | "
                  "max \\|ΔZ\\| vs the coarser level |",
                  "|---|---|---|---|---|---|---|"]
        for m in ens:
            s = m["summary"]
            dz = m.get("max_dZ_vs_coarser")
            lines.append(f"| {m['name']} | {s['front_max_lead']:+.3f} | {s['front_max_trail']:.3f} | "
                         f"{s['front_rms']:.3f} | {s['volume_change_pct_end']:+.2f} | {s['steps']} | "
                         f"{'–' if dz is None else f'{dz:.3f}'} |")
        lines += ["", f"Front max lead: min {leads.min():+.3f}, median {np.median(leads):+.3f}, "
                      f"max {leads.max():+.3f}; {int(np.sum(leads <= 0.35))} of {len(leads)} runs "
                      "within the +0.35 bound."]
        dzs = np.array([m["max_dZ_vs_coarser"] for m in ens if m.get("max_dZ_vs_coarser") is not None])
        if dzs.size and result["convergence"]:
            tol = result["convergence"]["tolerance"]
            lines += [f"Convergence measure against the a/{result['convergence']['coarse']} run: "
                      f"min {dzs.min():.3f}, median {np.median(dzs):.3f}, max {dzs.max():.3f}; "
                      f"{int(np.sum(dzs <= tol))} of {dzs.size} within {tol:.3f}."]
    if result.get("schemes"):
        lines += ["", f"## Scheme study at h = a/{result['scheme_resolution']} (slip walls)", "",
                  "| scheme | front max lead | front RMS | ΔV at end (%) | steps | CPU (s) | outcome |",
                  "|---|---|---|---|---|---|---|"]
        for sc in result["schemes"]:
            s = sc["summary"]
            if s.get("error") and "steps" not in s:
                lines.append(f"| {sc['name']} | – | – | – | – | – | {s['error']} |")
                continue
            lines.append(f"| {sc['name']} | {s['front_max_lead']:+.3f} | {s['front_rms']:.3f} | "
                         f"{s['volume_change_pct_end']:+.2f} | {s['steps']} | {s['cpu_s']:.1f} | "
                         f"{'ok' if not s.get('error') else s['error']} |")
    return "\n".join(lines) + "\n"


def write(result, out):
    from mfem_py.io import atomic_write_text, write_json
    from mfem_py.plot import save_figure
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "dam_break.json", result)
    atomic_write_text(out / "dam_break.md", markdown(result))
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    Te, Ze = load_martin_moyce_front()
    Tk, Zk = load_koshizuka_oka_front()
    te, He = load_martin_moyce_height()
    ax[0].plot(Te, Ze, "o", mfc="none", label="Martin & Moyce (1952), Table 2")
    ax[0].plot(Tk, Zk, "s", mfc="none", label="Koshizuka & Oka (1996)")
    ax[1].plot(te, He, "o", mfc="none", label="Martin & Moyce (1952), Table 6")
    for lv in result["levels"]:
        ls = "-" if lv["wall"] == "slip" else "--"
        lab = f"MFEM a/{lv['resolution']} {lv['wall']}"
        ax[0].plot(np.r_[0, lv["T"]], np.r_[1, lv["Z"]], ls, label=lab)
        ax[1].plot(np.r_[0, lv["tau"]], np.r_[1, lv["H"]], ls, label=lab)
        ax[2].plot(lv["T"], lv["volume_change_pct"], ls, label=lab)
    for lv in result.get("extra_levels", []):
        ax[0].plot(np.r_[0, lv["T"]], np.r_[1, lv["Z"]], ":", label=f"MFEM a/{lv['resolution']} slip")
    ax[0].set(xlabel="T = t √(2g/a)", ylabel="Z = x_front / a", xlim=(0, 3.2), title="surge front")
    ax[1].set(xlabel="τ = t √(g/a)", ylabel="H = h / (2a)", title="residual height")
    ax[2].set(xlabel="T", ylabel="volume change (%)", title="alpha-shape volume")
    for a_ in ax:
        a_.grid(alpha=0.3)
        a_.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "dam_break.png")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description="2-D dam-break verification")
    ap.add_argument("--quick", action="store_true", help="coarse levels only (a/8, a/12)")
    ap.add_argument("--no-ensemble", action="store_true",
                    help="skip the run-to-run spread at the finest level")
    ap.add_argument("--levels", type=int, nargs="+", default=None,
                    help="resolutions a/h to run instead of 10 20 40 (e.g. 40 80)")
    ap.add_argument("--no-schemes", action="store_true", help="skip the scheme study at a/20")
    ap.add_argument("--extra-levels", type=int, nargs="+", default=(),
                    help="finer resolutions run with slip walls only and reported on their own "
                         "(e.g. 80: about 4 min)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    logger.setLevel(logging.INFO)
    levels = tuple(args.levels) if args.levels else (QUICK if args.quick else FULL)
    res = run(levels, out=args.out,
              scheme_resolution=None if (args.quick or args.no_schemes) else 20,
              ensemble=None if (args.quick or args.no_ensemble) else ENSEMBLE,
              extra_levels=tuple(args.extra_levels))
    print(markdown(res))
    print(f"wrote {args.out}/dam_break.md, .json, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
