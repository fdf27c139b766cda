"""CPU time of the MFEM dam break against PySPH's stock 2-D dam break, in one session.

The two codes run interleaved (PySPH, MFEM, PySPH, MFEM, PySPH) so that both
see the same machine load; the ratio of the medians is the figure to read
on a shared machine. PySPH is not a dependency: install it into its own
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


def run_mfem():
    """CPU seconds (user + sys) and steps of the MFEM headline, in a fresh process."""
    code = ("import json, time; from threadpoolctl import threadpool_limits; "
            "from mfem_py.dambreak import run_dam_break\n"
            "with threadpool_limits(1):\n"
            "    r = run_dam_break(None, resolution=34, T_end=2.66)\n"
            "print(json.dumps({'steps': r.summary['steps']}))")
    c0 = _child_cpu()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return _child_cpu() - c0, json.loads(out.stdout.strip().splitlines()[-1])["steps"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pysph-python", required=True, help="interpreter with pysph installed")
    ap.add_argument("--repeats", type=int, default=2, help="MFEM runs (PySPH runs one more)")
    args = ap.parse_args(argv)
    run_pysph(args.pysph_python)  # warm-up: compiles PySPH's kernels
    pysph, mfem = [], []
    for k in range(2 * args.repeats + 1):
        if k % 2 == 0:
            pysph.append(run_pysph(args.pysph_python))
            print(f"PySPH: {pysph[-1][0]:.2f} s CPU, {pysph[-1][1]} steps", flush=True)
        else:
            mfem.append(run_mfem())
            print(f"MFEM : {mfem[-1][0]:.2f} s CPU, {mfem[-1][1]} steps", flush=True)
    mp, mm = np.median([c for c, _ in pysph]), np.median([c for c, _ in mfem])
    print(f"median CPU: MFEM {mm:.2f} s, PySPH {mp:.2f} s, ratio MFEM/PySPH {mm / mp:.2f}")
    print("JSON " + json.dumps({"pysph_cpu_s": [c for c, _ in pysph],
                                "pysph_steps": [s for _, s in pysph],
                                "mfem_cpu_s": [c for c, _ in mfem],
                                "mfem_steps": [s for _, s in mfem],
                                "ratio_of_medians": mm / mp, "time": time.ctime()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
