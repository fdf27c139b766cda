"""EDT merge rule and tolerance against the jitter of a near-lattice (Poisson errors).

``-Δu = f`` on the unit square / cube with ``u = Π sin(π x_k)`` (as
``verification/poisson_cube.py``), on a lattice of ``n`` intervals a side
whose interior nodes are moved uniformly by up to ``±a h`` (seed 1; boundary
nodes stay on the faces). For every jitter ``a`` and every rule, the MFEM
path (tessellation, Laplace functions, Galerkin assembly, PyAMG-CG) gives the
L2 and H1-seminorm errors, the number of sliver elements left (elements that
are a single simplex of relative measure below ``SLIVER_Q``), the merged
elements, the groups split by the validity check and the CG iterations.

Rules: ``centres`` (the previous one: neighbours merge when their
circumcentres and radii agree within ``δ h``; flat simplices never link two
groups) at ``δ = 1e-9``, and ``nodes`` (the default: node-to-sphere distance,
slivers and flat simplices join and link groups) at
``δ/h ∈ {1e-9, 1e-6, 1e-4, 1e-3, 1e-2, 3e-2, 0.1}``.

Usage::

    python verification/edt_tolerance.py            # 2-D n = 32, 3-D n = 12 (about 5 min)
    python verification/edt_tolerance.py --quick    # 2-D n = 8, 3-D n = 4
    python verification/edt_tolerance.py --out DIR

Writes ``edt_tolerance.md``, ``.json`` and ``.png`` into ``verification/results/``.
"""
from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

import mfem_py
from mfem_py.geometry import jitter, lattice
from mfem_py.tessellation import SLIVER_Q

sys.path.insert(0, str(Path(__file__).parent))
from poisson_cube import exact, exact_grad, on_boundary, script_main, source  # noqa: E402

logger = logging.getLogger("verification.edt_tolerance")

SEED = 1
#: jitter amplitudes (fractions of h)
AMPLITUDES = [0.0, 1e-12, 1e-10, 1e-8, 1e-7, 1e-6, 1e-4, 1e-3, 1e-2, 3e-2, 0.1, 0.25]
#: (merge rule, δ/h)
RULES = [("centres", 1e-9)] + [("nodes", d) for d in (1e-9, 1e-6, 1e-4, 1e-3, 1e-2, 3e-2, 0.1)]
FULL = {2: 32, 3: 12}
QUICK = {2: 8, 3: 4}


def cloud(dim, n, amplitude, seed=SEED):
    """Lattice of ``n`` intervals a side, interior nodes jittered by up to ``amplitude * h``."""
    h = 1.0 / n
    p = lattice([0.0] * dim, [1.0] * dim, h)
    return jitter(p, h, amplitude, fixed=on_boundary(p), seed=seed) if amplitude else p


def solve(points, merge, delta):
    """MFEM Poisson solve on ``points`` with one EDT rule; the row of figures
    (``error`` set and NaN figures where the pipeline raised)."""
    t0 = time.perf_counter()
    tess = mfem_py.Tessellation(points, delta=delta, merge=merge)
    t_tess = time.perf_counter() - t0
    dim = tess.dim
    A = mfem_py.Assembler(tess)
    try:
        K = A.K()
    except ValueError as err:  # the previous rule's open 7-node groups
        return {"l2": float("nan"), "h1": float("nan"), "slivers": -1, "merged": tess.n_merged,
                "elements": tess.n_elements, "split_groups": tess.n_split_groups,
                "cg_iterations": -1, "u_max": float("nan"), "tess_s": t_tess, "error": str(err)}
    u, info = mfem_py.solve_dirichlet(K, A.load(source), on_boundary(points), 0.0,
                                      method="sa" if dim == 3 else "rs", rtol=1e-10)
    l2, h1 = A.error_norms(u, exact, exact_grad, order=4)
    single = tess.element_size == dim + 1
    sliver = single & (tess.element_measure < SLIVER_Q * tess.element_h ** dim)
    return {"l2": l2, "h1": h1, "slivers": int(sliver.sum()), "merged": tess.n_merged,
            "elements": tess.n_elements, "split_groups": tess.n_split_groups,
            "cg_iterations": info.iterations, "u_max": float(u.max()), "tess_s": t_tess}


def run(levels=FULL, amplitudes=AMPLITUDES, rules=RULES, out=None, plot=True):
    """Every dimension, jitter and rule; returns ``{"rows": [...]}`` (and writes files)."""
    rows = []
    for dim, n in levels.items():
        for a in amplitudes:
            p = cloud(dim, n, a)
            for merge, delta in rules:
                r = {"dim": dim, "n": n, "nodes": len(p), "jitter": a, "rule": merge,
                     "delta": delta, **solve(p, merge, delta)}
                logger.info("%dD jitter %.0e %s %.0e: L2 %.4e H1 %.4e slivers %d CG %d", dim, a,
                            merge, delta, r["l2"], r["h1"], r["slivers"], r["cg_iterations"])
                rows.append(r)
    res = {"levels": {str(k): v for k, v in levels.items()}, "rows": rows}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        from mfem_py.io import atomic_write_text
        atomic_write_text(out / "edt_tolerance.json", json.dumps(res, indent=1))
        atomic_write_text(out / "edt_tolerance.md", markdown(res))
        if plot:
            _plot(res, out / "edt_tolerance.png")
    return res


def _label(merge, delta):
    return f"{merge} δ={delta:g}h"


def markdown(res):
    rows = res["rows"]
    out = ["# EDT merge rule and tolerance against the jitter of a near-lattice", "",
           "Poisson `-Δu = f`, `u = Π sin(πx_k)` on the unit square / cube, interior lattice "
           "nodes jittered uniformly by ±a·h (seed 1). Rule `centres`: the previous one "
           "(circumcentres and radii within δh); `nodes`: node-to-sphere distance (default). "
           "Slivers: single-simplex elements of relative measure < "
           f"{SLIVER_Q:g}. Each cell: L2 error / slivers left / CG iterations; ValueError: the "
           "assembly raised (a merged group without a closed surface).", ""]
    for dim in sorted({r["dim"] for r in rows}):
        sub = [r for r in rows if r["dim"] == dim]
        rules = list(dict.fromkeys((r["rule"], r["delta"]) for r in sub))
        out += [f"## {dim}-D, n = {sub[0]['n']} ({sub[0]['nodes']} nodes)", "",
                "| jitter a | " + " | ".join(_label(*k) for k in rules) + " |",
                "|---|" + "---|" * len(rules)]
        for a in dict.fromkeys(r["jitter"] for r in sub):
            cells = []
            for k in rules:
                r = next(x for x in sub if x["jitter"] == a and (x["rule"], x["delta"]) == k)
                cells.append("ValueError" if "error" in r else
                             f"{r['l2']:.3e} / {r['slivers']} / {r['cg_iterations']}")
            out.append(f"| {a:g} | " + " | ".join(cells) + " |")
        out += ["", "H1-seminorm errors:", "",
                "| jitter a | " + " | ".join(_label(*k) for k in rules) + " |",
                "|---|" + "---|" * len(rules)]
        for a in dict.fromkeys(r["jitter"] for r in sub):
            cells = [f"{next(x for x in sub if x['jitter'] == a and (x['rule'], x['delta']) == k)['h1']:.3e}"
                     for k in rules]
            out.append(f"| {a:g} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out) + "\n"


def _plot(res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = res["rows"]
    dims = sorted({r["dim"] for r in rows})
    fig, axes = plt.subplots(1, len(dims), figsize=(6.5 * len(dims), 4.5), squeeze=False)
    for ax, dim in zip(axes[0], dims):
        sub = [r for r in rows if r["dim"] == dim]
        lat = next(r["l2"] for r in sub if r["jitter"] == 0 and r["rule"] == "centres")
        ax.set_xscale("log")
        for k in dict.fromkeys((r["rule"], r["delta"]) for r in sub):
            pts = [(r["jitter"], r["l2"]) for r in sub
                   if (r["rule"], r["delta"]) == k and r["jitter"] > 0 and "error" not in r]
            a, e = np.array(pts).T
            style = "k-o" if k[0] == "centres" else "-."
            ax.loglog(a, e, style, label=_label(*k), lw=2 if k[0] == "centres" else 1, ms=4)
        crash = [r["jitter"] for r in sub if "error" in r]
        if crash:
            ax.plot(crash, [max(r["l2"] for r in sub if "error" not in r)] * len(crash), "kx",
                    ms=9, label="previous rule: ValueError")
        ax.axhline(lat, color="grey", ls=":", label="exact lattice")
        ax.axhline(1.5 * lat, color="grey", ls="--", lw=0.8, label="1.5 x lattice")
        ax.set_xlabel("jitter a (fraction of h)")
        ax.set_ylabel("L2 error")
        ax.set_title(f"{dim}-D, n = {sub[0]['n']}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    from mfem_py.plot import save_figure
    save_figure(fig, path)
    plt.close(fig)


def replot(out=Path(__file__).parent / "results"):
    """Redraw ``edt_tolerance.png`` from ``edt_tolerance.json``."""
    _plot(json.loads((Path(out) / "edt_tolerance.json").read_text()), Path(out) / "edt_tolerance.png")


def main(argv=None):
    return script_main(__doc__, run, markdown, (FULL, QUICK), "edt_tolerance", logger, argv)


if __name__ == "__main__":
    sys.exit(main())
