"""Per-step cost of the 2-D MFEM dam break (BLAS pinned to one thread).

For about 2,300, 10,000 and 40,000 fluid nodes (h = a/34, a/70, a/141), runs
the default solver and prints the time per stage — tessellation (Qhull
Delaunay, EDT merge, alpha-shape, node management), assembly, pressure
setup (AMG), pressure solve (CG), rest — as totals and per step, wall and
CPU, and one JSON line per size.

Headline: CPU time to T = 2.66 (t = 0.23 s for the 0.146 m column; the same
dimensionless problem as PySPH's stock 2-D dam break at t = 0.6 s) at about
2,300 fluid nodes. The larger sizes run to ``--T-large`` (default 0.5) only,
which is enough for a stable per-step breakdown.

Each size also reports a calibration (best of 20 Qhull Delaunay calls on
3,000 random points, before and after the run): on a shared machine the
same code runs up to 40 % slower at busy times, and the calibration tells
such runs apart.

Usage::

    python benchmarks/dam_break.py [--sizes 34 70 141] [--T-large 0.5]
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def calibration_ms(repeats=20):
    """Best-of-``repeats`` wall ms of one Qhull Delaunay of 3,000 random points
    (seed 0): a yardstick of the machine's speed at the time of the run, so
    that runs on a shared machine can be compared (the same call took 6.7 to
    10 ms on this machine within one hour)."""
    from scipy.spatial import Delaunay
    p = np.random.default_rng(0).random((3000, 2))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        Delaunay(p)
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def bench(resolution, T_end):
    from threadpoolctl import threadpool_limits
    from mfem_py.dambreak import run_dam_break
    from mfem_py.tessellation import delaunay_backend

    with threadpool_limits(1):
        w0, c0 = time.perf_counter(), time.process_time()
        res = run_dam_break(None, resolution=resolution, T_end=T_end)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    s = res.summary
    tm = s["timings"]
    steps = s["steps"]
    stages = {
        "delaunay": tm["tess_delaunay"], "edt_merge": tm["tess_merge"],
        "alpha_shape": tm["tess_alpha"], "node_management": tm["node_management"],
        "tessellation_other": tm["tessellation"] - tm["tess_delaunay"] - tm["tess_merge"]
        - tm["tess_alpha"] - tm["node_management"],
        "assembly": tm["assembly"], "pressure_setup": tm["pressure_setup"],
        "pressure_solve": tm["pressure_solve"], "rest": tm["rest"],
    }
    diag = wall - tm["wall"]  # front/height/probe diagnostics of the driver
    return {"resolution": resolution, "T_end": T_end, "n_fluid": res.params["n_fluid"],
            "n_fluid_end": res.series["n_fluid"][-1], "n_wall": res.params["n_wall"],
            "steps": steps, "wall_s": wall, "cpu_s": cpu, "solver_wall_s": tm["wall"],
            "solver_cpu_s": tm["cpu"], "diagnostics_wall_s": diag,
            "stages_wall_s": stages,
            "per_step_ms": {k: 1e3 * v / max(steps, 1) for k, v in stages.items()},
            "front_max_lead": s.get("front_max_lead"), "volume_change_pct": s["volume_change_pct_end"],
            "delaunay_backend": delaunay_backend(2)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[34, 70, 141],
                    help="resolutions a/h (34: ~2,300 fluid nodes)")
    ap.add_argument("--T-headline", type=float, default=2.66)
    ap.add_argument("--T-large", type=float, default=0.5)
    args = ap.parse_args(argv)
    for k, res in enumerate(args.sizes):
        T = args.T_headline if k == 0 else args.T_large
        cal0 = calibration_ms()
        r = bench(res, T)
        r["calibration_qhull_3000_ms"] = [round(cal0, 3), round(calibration_ms(), 3)]
        ps = r["per_step_ms"]
        print(f"a/{res} ({r['delaunay_backend']} Delaunay): {r['n_fluid']} fluid (+{r['n_wall']} wall) nodes, {r['steps']} steps to "
              f"T = {T}: {r['cpu_s']:.1f} s CPU, {r['wall_s']:.1f} s wall "
              f"(solver {r['solver_cpu_s']:.1f} s CPU; calibration Qhull(3000) "
              f"{r['calibration_qhull_3000_ms'][0]:.2f} / {r['calibration_qhull_3000_ms'][1]:.2f} ms "
              "before / after)")
        print("   per step (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in ps.items()))
        print("JSON " + json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
