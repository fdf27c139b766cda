"""What each part of the default scheme costs on the PySPH-comparison dam break.

The headline case of ``benchmarks/pysph_compare.py`` (h = a/34, 2,312 fluid
nodes, to T = 2.66; the solver alone) is run with the default scheme and
with one of its parts switched off at a time, interleaved (one run of each,
repeated), each in a fresh process with BLAS pinned to one thread. Printed
per variant: the median CPU and wall seconds, the steps, and the median
per-stage breakdown (tessellation: Qhull Delaunay, EDT merge, alpha-shape;
node management, assembly, pressure setup, pressure solve, rest) from the
solver's timings, and the ratio of its CPU to the default's; then one JSON
line. On a shared machine read the ratios of one run, not the seconds.

Variants: ``default``; ``no volume correction`` (its extra solve per step,
``volume_correction=None``); ``no shifting``; ``no close-pair merge``;
``EDT by circumcentres`` (the earlier grouping rule, ``edt="centres"``);
``scheme before`` (all of those and the keep-out off).

Usage::

    python benchmarks/scheme_cost.py [--repeats 3]
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys

import numpy as np

VARIANTS = {
    "default": {},
    "no volume correction": {"volume_correction": None, "volume_relax": None},
    "no shifting": {"shift": None},
    "no close-pair merge": {"merge_gamma": None},
    "EDT by circumcentres": {"edt": "centres"},
    "scheme before": {"volume_correction": None, "volume_relax": None, "shift": None,
                      "merge_gamma": None, "wall_clearance": None},
}

STAGES = ("tess_delaunay", "tess_merge", "tess_alpha", "node_management", "assembly",
          "pressure_setup", "pressure_solve", "rest")

_CODE = """
import json, time
from threadpoolctl import threadpool_limits
from mfem_py.dambreak import dam_break_scales, dam_break_solver
solver, _ = dam_break_solver(34, **json.loads({opts!r}))
t_end = dam_break_scales(34, 0.146, 0.292, T_end=2.66)[3]
with threadpool_limits(1):
    w0 = time.perf_counter()
    solver.run(t_end)
    wall = time.perf_counter() - w0
print(json.dumps({{"steps": solver.step_count, "wall": wall, "timings": solver.timings}}))
"""


def _child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_variant(options):
    """CPU seconds of a fresh process running the case, and its steps/wall/timings."""
    c0 = _child_cpu()
    out = subprocess.run([sys.executable, "-c", _CODE.format(opts=json.dumps(options))],
                         capture_output=True, text=True, check=True)
    return _child_cpu() - c0, json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    runs = {name: [] for name in VARIANTS}
    for _ in range(args.repeats):
        for name, opts in VARIANTS.items():
            runs[name].append(run_variant(opts))
    base = float(np.median([c for c, _ in runs["default"]]))
    summary = {}
    print(f"{'variant':22s} {'CPU s':>7s} {'wall s':>7s} {'steps':>6s} {'ratio':>6s}  "
          + " ".join(f"{s:>15s}" for s in STAGES))
    for name, rs in runs.items():
        cpu = float(np.median([c for c, _ in rs]))
        wall = float(np.median([r["wall"] for _, r in rs]))
        stages = {s: float(np.median([r["timings"][s] for _, r in rs])) for s in STAGES}
        steps = int(np.median([r["steps"] for _, r in rs]))
        summary[name] = {"cpu_s": cpu, "wall_s": wall, "steps": steps, "ratio": cpu / base,
                         "stages_wall_s": stages}
        print(f"{name:22s} {cpu:7.2f} {wall:7.2f} {steps:6d} {cpu / base:6.3f}  "
              + " ".join(f"{stages[s]:15.2f}" for s in STAGES))
    print("JSON " + json.dumps({"repeats": args.repeats, "variants": summary}))
    return summary


if __name__ == "__main__":
    main()
