"""The ``mfem-py`` command line.

::

    mfem-py list                          # the built-in cases
    mfem-py run CASE [options]            # a built-in case by name, or a TOML case file
    mfem-py dam-break [options]           # alias of: mfem-py run dam-break
    mfem-py --help
"""
from __future__ import annotations

import argparse
import logging
import math
import sys
from dataclasses import replace
from pathlib import Path

__all__ = ["main", "build_parser"]


def _number(kind, lo=None, hi=None, lo_open=False):
    """An argparse type: a finite number in a range, with a message that names it."""
    def parse(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo)) or \
                (hi is not None and v > hi):
            rng = f"{'>' if lo_open else '>='} {lo}" if hi is None else \
                f"in {'(' if lo_open else '['}{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"{text} is not a finite value {rng}")
        return v
    return parse


_POSITIVE = _number(float, 0.0, lo_open=True)


def _add_run_options(p):
    """Options shared by ``run`` and ``dam-break`` (every one with its unit)."""
    p.add_argument("--resolution", type=_number(int, 2),
                   help="nodes across the case's reference length (the column width of a dam "
                        "break, H/N for Lobovsky's tank): node spacing h = length/N (m)")
    p.add_argument("--t-end", type=_POSITIVE, default=None,
                   help="end time t (s); default: the case's own")
    p.add_argument("--out", default=None, help="output folder (default mfem_out/<case>)")
    p.add_argument("--method", choices=["mfem", "sph"], default="mfem", help="particle method")
    p.add_argument("--wall", choices=["slip", "noslip"], default=None,
                   help="wall condition of the case's walls (MFEM; default: the case's)")
    p.add_argument("--sph-wall", choices=["fixed", "repulsive", "reflection"], default="fixed",
                   help="SPH wall model: layers of fixed particles, Monaghan (1994) repulsive "
                        "boundary particles, or perfect reflection")
    p.add_argument("--cfl", type=_number(float, 0.0, 1.0, lo_open=True), default=0.25,
                   help="Courant number C in dt = C h / max|v| (dimensionless, 0 < C <= 1)")
    p.add_argument("--dt-max", type=_POSITIVE, default=1e-3, help="time-step cap (s)")
    p.add_argument("--theta", type=_number(float, 0.0, 1.0), default=1.0,
                   help="pressure increment theta in [0, 1] (1: incremental scheme)")
    p.add_argument("--stabilization", type=_number(float, 0.0), default=1.0,
                   help="weight of the pressure-gradient-projection stabilisation "
                        "(dimensionless, 0: off)")
    p.add_argument("--alpha", type=_POSITIVE, default=1.25,
                   help="alpha-shape parameter: keep elements with circumradius < alpha*h")
    p.add_argument("--frames", type=_number(int, 1), default=None,
                   help="number of output times (VTU files and GIF frames)")
    p.add_argument("--no-vtu", action="store_true", help="do not write VTU/PVD files")


def build_parser():
    """Argument parser of ``mfem-py`` (every option documented with its unit)."""
    p = argparse.ArgumentParser(
        prog="mfem-py",
        description="Meshless Finite Element Method (MFEM) and SPH particle simulations of "
                    "free-surface flow. SI units throughout.")
    p.add_argument("--verbose", "-v", action="count", default=0,
                   help="more log output (-v: INFO, -vv: DEBUG)")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the built-in cases")
    r = sub.add_parser("run", help="run a built-in case by name or a TOML case file",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    r.add_argument("case", help="a built-in case (see mfem-py list) or a .toml case file")
    _add_run_options(r)
    d = sub.add_parser(
        "dam-break", help="2-D dam break (Koshizuka & Oka geometry) against Martin & Moyce",
        description="2-D dam break: a water column a = 0.146 m wide and 0.292 m high released "
                    "in a 0.584 m wide tank with walls 0.584 m high (Koshizuka & Oka 1996). "
                    "Writes VTU+PVD (ParaView), PNG snapshots, a GIF, CSV time series (front, "
                    "residual height, volume, energies, probe pressures), a Z(T)/H(tau) plot "
                    "against Martin & Moyce (1952) and a JSON of parameters and package "
                    "versions into --out. The same as: mfem-py run dam-break.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    _add_run_options(d)
    d.add_argument("--probes", type=_POSITIVE, nargs="+", default=[0.01, 0.05, 0.1],
                   help="heights (m) of the pressure probes on the far wall")
    return p


def _case(args):
    """The case the arguments name, with their overrides."""
    from .cases import CASES, get_case, load_case
    name = "dam-break" if args.command == "dam-break" else args.case
    params = {}
    if args.resolution is not None:
        params["resolution"] = args.resolution
    if args.command == "dam-break":
        params["probe_heights"] = tuple(args.probes)
    if args.wall is not None:
        params["wall"] = args.wall
    if name in CASES:
        case = get_case(name, **params)
    elif name.endswith(".toml") or Path(name).exists():
        if params.keys() - {"wall"}:
            raise ValueError("--resolution applies to built-in cases; set h in the case file")
        case = load_case(name)
    else:
        raise ValueError(f"unknown case {name!r}; built-in cases: {', '.join(CASES)} "
                         f"(or a .toml case file)")
    changes = {k: v for k, v in (("t_end", args.t_end), ("frames", args.frames)) if v is not None}
    return replace(case, **changes) if changes else case


def _report(case, res, method, out):
    s = res.summary
    n = case.params.get("resolution")
    spacing = f"a/{n}" if case.kind == "dam-break" and n else f"{case.h:.4g} m"
    print(f"{case.name.replace('_', ' ')} ({method}, h = {spacing}): {s['steps']} steps to "
          f"t = {s['t']:.4f} s in {s['wall_s']:.1f} s wall / {s['cpu_s']:.1f} s CPU")
    if "front_max_lead" in s:
        print(f"  front vs Martin & Moyce (T <= 3): max lead {s['front_max_lead']:+.3f}, "
              f"max trail {s['front_max_trail']:.3f}, RMS {s['front_rms']:.3f}")
    elif "sensor1_medians" in s:
        print(f"  first impact on the far wall at T = {s['first_rise_T']:.3f} "
              f"(experiment {s['first_rise_T_exp']:.3f})")
    else:
        print(f"  reference: {s['reference']}")
    print(f"  volume change: {s['volume_change_pct_end']:+.2f} % at the end, "
          f"max |dV| {s['max_abs_volume_change_pct']:.2f} %")
    print(f"outputs written to {out.resolve()}:")
    for k, v in res.files.items():
        print(f"  {k:12s} {v}")


def _run(args, case):
    from .driver import run
    from .flow import FlowError
    from .progress import Progress
    from .sph.integrator import SimulationDiverged

    out = Path(args.out) if args.out else Path("mfem_out") / case.name
    if args.method == "sph":
        options = {"wall": args.sph_wall}
    else:
        options = dict(cfl=args.cfl, dt_max=args.dt_max, theta=args.theta,
                       stabilization=args.stabilization, alpha=args.alpha)
    try:
        with Progress(case.t_end) as prog:
            res = run(case, args.method, out, prog, write_vtu=not args.no_vtu, **options)
    except (FlowError, SimulationDiverged) as err:
        print(f"mfem-py: error: the run stopped: {err}; the outputs so far are in "
              f"{out.resolve()}", file=sys.stderr)
        return 1
    _report(case, res, args.method, out)
    return 0


def main(argv=None):
    """Entry point of the ``mfem-py`` console script (BLAS pinned to one thread)."""
    from threadpoolctl import threadpool_limits

    parser = build_parser()
    args = parser.parse_args(argv)
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if args.command == "list":
        from .cases import list_cases
        for name, doc in list_cases():
            print(f"{name:20s} {doc}")
        return 0
    try:
        case = _case(args)
    except (ValueError, TypeError) as err:
        print(f"mfem-py: error: {err}", file=sys.stderr)
        return 2
    with threadpool_limits(1):
        return _run(args, case)


if __name__ == "__main__":
    sys.exit(main())
