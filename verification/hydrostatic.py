"""Hydrostatic tank: water at rest for 1 s.

Water of depth ``H`` in an open tank of width ``2H`` (walls ``1.5 H`` high),
started from the rest pressure. Checks, for each scheme: bottom pressure
against ``ρ g H``, the largest spurious speed against ``sqrt(g H)``, and the
change of the alpha-shape volume. Schemes compared (the evidence for the
solver's default, see the README):

* ``θ=1, stab`` — incremental projection + pressure-gradient-projection
  stabilisation (the default);
* ``θ=1``       — incremental, no stabilisation;
* ``θ=0.5``, ``θ=0`` — partially / non-incremental (no stabilisation term;
  the splitting itself stabilises).

Node clouds: the lattice, and the lattice with its interior fluid nodes
jittered by up to ±0.25 h.

Usage::

    python verification/hydrostatic.py [--quick] [--out DIR]

Writes ``hydrostatic.md``, ``.json`` and ``.png``.
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

from mfem_py.cases import tank_state
from mfem_py.flow import FlowError, FlowSolver, FluidProperties
from mfem_py.geometry import jitter

logger = logging.getLogger("verification.hydrostatic")

G = 9.81
RHO = 1000.0

SCHEMES = {
    "theta=1, stab": dict(theta=1.0, stabilization=1.0),
    "theta=1": dict(theta=1.0, stabilization=0.0),
    "theta=0.5": dict(theta=0.5, stabilization=0.0),
    "theta=0": dict(theta=0.0, stabilization=0.0),
}


def run_case(depth=0.1, resolution=20, t_end=1.0, jitter_amplitude=0.0, seed=4099, **scheme):
    """Run one hydrostatic tank; returns a dict of the measured figures and time series."""
    H = depth
    h = H / resolution
    state, walls = tank_state([0.0, 0.0], [2 * H, H], 2 * H, 1.5 * H, h)
    if jitter_amplitude > 0:
        x = state.x
        inner = state.fluid & (x[:, 1] < H - 0.5 * h) & (x[:, 0] > 0.5 * h) & \
            (x[:, 0] < 2 * H - 0.5 * h)
        state.x = jitter(x, h, jitter_amplitude, fixed=~inner, seed=seed)
    solver = FlowSolver(state, FluidProperties(density=RHO, viscosity=1e-3, gravity=(0.0, -G)),
                        h, walls=walls, **scheme)
    tess0 = solver.set_initial_pressure()
    V0 = tess0.volume
    series = {"t": [], "p_bottom": [], "v_max": [], "volume": []}
    t0, c0 = time.perf_counter(), time.process_time()

    def bottom_pressure(s):
        m = s.is_wall & (np.abs(s.x[:, 1]) < 1e-9 * h) & (s.x[:, 0] > 0.5 * h) & \
            (s.x[:, 0] < 2 * H - 0.5 * h)
        return float(np.mean(s.p[m]))

    class Diverged(Exception):
        pass

    def record(sol, rec):
        if rec.max_speed > np.sqrt(G * H):  # water "at rest" moving at sqrt(gH): unstable
            raise Diverged(f"diverged: max|v| = {rec.max_speed:.2f} m/s > sqrt(gH) at "
                           f"t = {sol.t:.3f} s")
        series["t"].append(sol.t)
        series["p_bottom"].append(bottom_pressure(sol.state))
        series["v_max"].append(rec.max_speed)
        series["volume"].append(rec.volume)

    error = None
    try:
        solver.run(t_end, callback=record)
    except (FlowError, Diverged) as err:  # an unstable scheme is a result, not a crash
        error = str(err)
    vmax = float(np.max(series["v_max"]))
    return {
        "scheme": scheme, "resolution": resolution, "h": h, "jitter": jitter_amplitude,
        "n_fluid": int(solver.state.fluid.sum()), "steps": solver.step_count,
        "p_bottom_rel": series["p_bottom"][-1] / (RHO * G * H),
        "v_max_rel": vmax / np.sqrt(G * H),
        "volume_change_pct": 100 * (series["volume"][-1] / V0 - 1),
        "max_volume_change_pct": 100 * float(np.max(np.abs(np.array(series["volume"]) / V0 - 1))),
        "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
        "t_reached": solver.t, "error": error,
        "series": series,
    }


def run(resolution=20, t_end=1.0, out=None):
    rows = []
    for name, scheme in SCHEMES.items():
        for jit in (0.0, 0.25):
            r = run_case(resolution=resolution, t_end=t_end, jitter_amplitude=jit, **scheme)
            r["name"] = name
            logger.info("%-14s jitter %.2f: p_b/rho g H = %.4f, max|v|/sqrt(gH) = %.2e, "
                         "dV = %.3f %%", name, jit, r["p_bottom_rel"], r["v_max_rel"],
                         r["volume_change_pct"])
            rows.append(r)
    if out is not None:
        write(rows, Path(out), t_end)
    return rows


def markdown(rows, t_end):
    lines = ["# Hydrostatic tank", "",
             f"Depth H = 0.1 m, tank 0.2 m wide, h = H/{rows[0]['resolution']}, {t_end} s, "
             "dt = min(1e-3 s, 0.25 h/|v|max). Targets (default scheme): "
             "|p_b/(ρgH) − 1| < 2 %, max|v| < 0.01 √(gH), |ΔV| < 0.5 %.", "",
             "| scheme | cloud | p_bottom / ρgH | max|v| / √(gH) | ΔV at end (%) | max |ΔV| (%) | steps | CPU (s) | outcome |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cloud = "lattice" if r["jitter"] == 0 else f"jittered ±{r['jitter']} h"
        lines.append(f"| {r['name']} | {cloud} | {r['p_bottom_rel']:.4f} | {r['v_max_rel']:.2e} | "
                     f"{r['volume_change_pct']:+.3f} | {r['max_volume_change_pct']:.3f} | "
                     f"{r['steps']} | {r['cpu_s']:.1f} | "
                     f"{'ok' if r['error'] is None else 'stopped at t = %.3f s: %s' % (r['t_reached'], r['error'].split(':')[0])} |")
    return "\n".join(lines) + "\n"


def write(rows, out, t_end):
    from mfem_py.io import atomic_write_text, write_json
    from mfem_py.plot import save_figure
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "hydrostatic.json", rows)
    atomic_write_text(out / "hydrostatic.md", markdown(rows, t_end))
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for r in rows:
        lab = f"{r['name']}, {'lattice' if r['jitter'] == 0 else 'jittered'}"
        t = np.array(r["series"]["t"])
        ax[0].semilogy(t, np.maximum(np.array(r["series"]["v_max"]) / np.sqrt(G * 0.1), 1e-16),
                       label=lab)
        ax[1].plot(t, np.array(r["series"]["p_bottom"]) / (RHO * G * 0.1), label=lab)
    ax[0].axhline(0.01, color="k", ls=":", label="target")
    ax[0].set(xlabel="t (s)", ylabel="max|v| / √(gH)", title="spurious velocity")
    ax[1].set(xlabel="t (s)", ylabel="p_bottom / (ρ g H)", title="bottom pressure")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "hydrostatic.png")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description="Hydrostatic tank verification")
    ap.add_argument("--quick", action="store_true", help="coarse and short (h = H/10, 0.2 s)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    logger.setLevel(logging.INFO)
    res, t_end = (10, 0.2) if args.quick else (20, 1.0)
    rows = run(res, t_end, out=args.out)
    print(markdown(rows, t_end))
    print(f"wrote {args.out}/hydrostatic.md, .json, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
