"""CPU time of the MFEM dam break against PySPH's stock 2-D dam break, in one session.

The codes run interleaved (PySPH, MFEM example, MFEM solver, PySPH, ...) so
that all see the same machine load; the ratios of the medians are the
figures to read on a shared machine. "MFEM example" is the dam-break
example with its per-step front, height and probe diagnostics; "MFEM
solver" the same solver without them, which is what PySPH's run does (it
computes its front from output files afterwards; with ``--pfreq 100000`` it
writes none). PySPH is not a dependency: install it into its own
environment (``python -m venv /tmp/pysph_venv && /tmp/pysph_venv/bin/pip
install pysph==1.0b2``, about 4 minutes to build) and pass its interpreter.
Its first run compiles the kernels (about 14 s, cached in ``~/.pysph``); a
warm-up run is done first and not counted.

PySPH case: ``pysph.examples.dam_break_2d --tf 0.6`` (dx = 0.03: 2,278 fluid
and 1,660 wall particles, WCSPH), one thread. MFEM case: the headline of
``benchmarks/dam_break.py`` (h = a/34, 2,312 fluid nodes, to T = 2.66, the
same dimensionless time).

Usage::

    python benchmarks/pysph_compare.py --pysph-python /tmp/pysph_venv/bin/python [--repeats 2]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_pysph(python):
    """CPU seconds (user + sys) of one PySPH dam break to t = 0.6 s."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as out:
        c0 = _child_cpu()
        # the stock script plots after the run and fails without matplotlib: the
        # solve is complete by then, so the exit status is not checked
        subprocess.run([python, "-m", "pysph.examples.dam_break_2d", "--tf", "0.6",
                        "--directory", out, "--pfreq", "100000"], env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        cpu = _child_cpu() - c0
        # the last output file is numbered by the final iteration
        nums = [int(p.stem.rsplit("_", 1)[1]) for p in Path(out).glob("dam_break_2d_*.npz")]
        steps = max(nums) if nums else None
    return cpu, steps


_MFEM_CODE = {
    # the dam-break example: solver plus its per-step diagnostics (front, height, probes)
    "example": ("import json; from threadpoolctl import threadpool_limits\n"
                "from mfem_py.dambreak import run_dam_break\n"
                "with threadpool_limits(1):\n"
                "    r = run_dam_break(None, resolution=34, T_end=2.66)\n"
                "print(json.dumps({'steps': r.summary['steps']}))"),
    # the solver alone, like PySPH's run (which computes its diagnostics afterwards)
    "solver": ("import json; from threadpoolctl import threadpool_limits\n"
               "from mfem_py.dambreak import dam_break_scales, dam_break_solver\n"
               "solver, _ = dam_break_solver(34)\n"
               "t_end = dam_break_scales(34, 0.146, 0.292, T_end=2.66)[3]\n"
               "with threadpool_limits(1):\n"
               "    solver.run(t_end)\n"
               "print(json.dumps({'steps': solver.step_count}))"),
}


def run_mfem(mode="example"):
    """CPU seconds (user + sys) and steps of the MFEM headline, in a fresh process.

    ``mode="example"``: :func:`mfem_py.dambreak.run_dam_break` (with the
    per-step front, height and probe diagnostics of the example);
    ``"solver"``: the same solver without them.
    """
    c0 = _child_cpu()
    out = subprocess.run([sys.executable, "-c", _MFEM_CODE[mode]], capture_output=True,
                         text=True, check=True)
    return _child_cpu() - c0, json.loads(out.stdout.strip().splitlines()[-1])["steps"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pysph-python", required=True, help="interpreter with pysph installed")
    ap.add_argument("--repeats", type=int, default=2,
                    help="MFEM runs of each mode (PySPH runs one more)")
    args = ap.parse_args(argv)
    run_pysph(args.pysph_python)  # warm-up: compiles PySPH's kernels
    pysph, mfem, solver = [], [], []
    for k in range(args.repeats):
        pysph.append(run_pysph(args.pysph_python))
        print(f"PySPH       : {pysph[-1][0]:.2f} s CPU, {pysph[-1][1]} steps", flush=True)
        mfem.append(run_mfem("example"))
        print(f"MFEM example: {mfem[-1][0]:.2f} s CPU, {mfem[-1][1]} steps", flush=True)
        solver.append(run_mfem("solver"))
        print(f"MFEM solver : {solver[-1][0]:.2f} s CPU, {solver[-1][1]} steps", flush=True)
    pysph.append(run_pysph(args.pysph_python))
    print(f"PySPH       : {pysph[-1][0]:.2f} s CPU, {pysph[-1][1]} steps", flush=True)
    mp = np.median([c for c, _ in pysph])
    me, ms = np.median([c for c, _ in mfem]), np.median([c for c, _ in solver])
    print(f"median CPU: PySPH {mp:.2f} s; MFEM example {me:.2f} s (ratio {me / mp:.2f}), "
          f"MFEM solver {ms:.2f} s (ratio {ms / mp:.2f})")
    print("JSON " + json.dumps({"pysph_cpu_s": [c for c, _ in pysph],
                                "pysph_steps": [s for _, s in pysph],
                                "mfem_example_cpu_s": [c for c, _ in mfem],
                                "mfem_solver_cpu_s": [c for c, _ in solver],
                                "mfem_steps": [s for _, s in mfem + solver],
                                "ratio_example": me / mp, "ratio_solver": ms / mp,
                                "time": time.ctime()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
