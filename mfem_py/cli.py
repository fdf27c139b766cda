"""The ``mfem-py`` command line.

::

    mfem-py list                          # the built-in cases
    mfem-py run CASE [options]            # a built-in case by name, or a TOML case file
    mfem-py dam-break [options]           # alias of: mfem-py run dam-break
    mfem-py resume DIR                    # continue an interrupted run from its checkpoint
    mfem-py --help

Exit codes: 0 done, 1 the run stopped with an error (its outputs are kept), 2 a mistake in
the command or its files (nothing written), 130 / 143 interrupted by SIGINT / SIGTERM (the
outputs and a checkpoint are written: ``mfem-py resume DIR`` continues).
"""
from __future__ import annotations

import argparse
import logging
import math
import shlex
import signal
import sys
from dataclasses import replace
from pathlib import Path

from .schemes import SCHEMES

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


def _every(text):
    """``--checkpoint-every``: a number of steps (``100``) or a simulated time (``0.05s``)."""
    t = text.strip()
    try:
        if t.endswith("s"):
            return _POSITIVE(t[:-1])
        if t.isdigit() and int(t) >= 1:
            return int(t)
    except argparse.ArgumentTypeError:
        pass
    raise argparse.ArgumentTypeError(f"{text!r} is neither a number of steps >= 1 (e.g. 100) "
                                     f"nor a simulated time in seconds (e.g. 0.05s)")


def _add_run_options(p):
    """Options shared by ``run`` and ``dam-break`` (every one with its unit)."""
    p.add_argument("--resolution", type=_number(int, 2),
                   help="nodes across the case's reference length (the column width of a dam "
                        "break, H/N for Lobovsky's tank): node spacing h = length/N (m)")
    p.add_argument("--t-end", type=_POSITIVE, default=None,
                   help="end time t (s); default: the case's own")
    p.add_argument("--out", default=None, help="output folder (default mfem_out/<case>)")
    p.add_argument("--method", choices=["mfem", "sph"], default="mfem", help="particle method")
    p.add_argument("--wall", choices=["slip", "noslip", "wallfunction"], default=None,
                   help="wall condition of the case's walls (MFEM; default: the case's); "
                        "wallfunction: free slip with the log-law wall shear on the fluid "
                        "next to the wall")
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
    p.add_argument("--scheme", choices=list(SCHEMES), default="default",
                   help="MFEM option set: friction = log-law wall function, dense-node merge "
                        "0.5 and spacing floor 0.5 (for wall loads after an impact); sheet = "
                        "friction with the run-up sheet kept in the tank (wall-row pressure "
                        "limit, wall-top separation, no insertion at the free surface); see "
                        "docs/impact.md; options given explicitly win")
    p.add_argument("--dense-beta", type=_POSITIVE, default=None,
                   help="merge an interior fluid node whose lumped measure is below "
                        "beta*h^dim with its nearest neighbour (dimensionless; default: off)")
    p.add_argument("--spread-gamma", type=_POSITIVE, default=None,
                   help="push fluid pairs closer than gamma*h apart to gamma*h about their "
                        "mass centre (dimensionless, above the merge's 0.4; default: off)")
    p.add_argument("--insert-omega", type=_POSITIVE, default=None,
                   help="node insertion: split a kept fluid element whose measure per "
                        "sub-simplex exceeds omega*h^dim (dimensionless; default: 1.0; "
                        "0.8 measured in docs/impact.md)")
    p.add_argument("--frames", type=_number(int, 1), default=None,
                   help="number of output times (VTU files and GIF frames)")
    p.add_argument("--no-vtu", action="store_true", help="do not write VTU/PVD files")
    p.add_argument("--checkpoint-every", type=_every, default=None, metavar="N|Ts",
                   help="write a checkpoint every N steps or every T seconds of simulated "
                        "time (e.g. 200 or 0.1s); an interrupted run writes one in any case")
    p.add_argument("--overwrite", action="store_true",
                   help="write into an output folder that holds other files (removes only the "
                        "files of an earlier mfem-py run there)")
    p.add_argument("--force", action="store_true",
                   help="run even when the estimate exceeds half the memory or an hour")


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
    rs = sub.add_parser("resume", help="continue an interrupted run from its checkpoint",
                        description="Continue the run in DIR from its last checkpoint, with "
                                    "the case and options it was started with; the rows and "
                                    "frames written after the checkpoint are dropped, and the "
                                    "run ends as the uninterrupted one would.")
    rs.add_argument("dir", help="the output folder of the run")
    return p


#: The flow options that have a flag of their own (off or the solver's default when not given).
_FLOW_FLAGS = ("dense_beta", "spread_gamma", "insert_omega")

#: The options a resumed run takes from the command that started it.
_RECIPE_KEYS = ("resolution", "t_end", "probes", "wall", "frames", "method", "sph_wall", "cfl",
                "dt_max", "theta", "stabilization", "alpha", *_FLOW_FLAGS, "no_vtu",
                "checkpoint_every")


def _recipe(args):
    """How to build this run again (stored in its checkpoints for ``mfem-py resume``)."""
    from .cases import CASES
    from .schemes import scheme_options
    name = "dam-break" if args.command == "dam-break" else args.case
    recipe = {"command": args.command, "case": name, "case_file": None,
              **{k: getattr(args, k, None) for k in _RECIPE_KEYS}}
    if args.scheme != "default":
        if recipe["method"] != "mfem":
            raise _Mistake(f"--scheme {args.scheme} is an MFEM option set; SPH has --sph-wall")
        case_kw, flow_kw = scheme_options(args.scheme)
        for key, value in {**case_kw, **flow_kw}.items():
            if recipe.get(key) is None:  # an option given explicitly wins
                recipe[key] = value
    if name not in CASES and Path(name).is_file():
        from .cases.casefile import read_case_text
        recipe["case_file"] = read_case_text(name)
    return recipe


def _case(recipe):
    """The case a recipe (:func:`_recipe`) names, with its overrides."""
    from .cases import CASES, case_from_text, get_case
    name = recipe["case"]
    params = {}
    if recipe["resolution"] is not None:
        params["resolution"] = recipe["resolution"]
    if recipe["command"] == "dam-break":
        params["probe_heights"] = tuple(recipe["probes"])
    if recipe["wall"] is not None:
        params["wall"] = recipe["wall"]
    if name in CASES:
        case = get_case(name, **params)
    elif recipe["case_file"] is not None:
        if "resolution" in params:
            raise ValueError("--resolution applies to built-in cases; set h in the case file")
        if "wall" in params:
            raise ValueError("--wall applies to built-in cases; set each wall's condition in "
                             "the case file")
        case = case_from_text(recipe["case_file"], name)
    elif name.endswith(".toml"):
        raise ValueError(f"cannot read case file {name}: no such file")
    else:
        raise ValueError(f"unknown case {name!r}; built-in cases: {', '.join(CASES)} "
                         f"(or a .toml case file)")
    changes = {k: recipe[k] for k in ("t_end", "frames") if recipe[k] is not None}
    return replace(case, **changes) if changes else case


def _report(case, res, method, out):
    s = res.summary
    n = case.params.get("resolution")
    spacing = f"{case.h:.4g} m"
    # name the column length that the resolution divides (a: width, H: height; see --resolution)
    for name, key in (("a", "column_width"), ("H", "column_height")):
        if n and math.isclose(n * case.h, case.geometry.get(key) or math.nan, rel_tol=1e-9):
            spacing = f"{name}/{n}"
            break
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


class _Mistake(Exception):
    """A mistake in the command or its files: one error line, exit code 2, nothing written."""


def _options(recipe):
    if recipe["method"] == "sph":
        return {"wall": recipe["sph_wall"]}
    from .schemes import split_options
    opts = {k: recipe[k] for k in ("cfl", "dt_max", "theta", "stabilization", "alpha")}
    # the flags' and the schemes' flow options (recipes of earlier runs lack some keys)
    extra = set(_FLOW_FLAGS).union(*(split_options(o)[1] for o in SCHEMES.values()))
    for key in sorted(extra):
        if recipe.get(key) is not None:
            opts[key] = recipe[key]
    return opts


def _check_cost(case, recipe, force):
    """Print the estimate of a large run; refuse one above half the memory or an hour."""
    from .estimate import estimate
    est = estimate(case, recipe["method"], **_options(recipe))
    why = est.refusal()
    if est.large or why:
        print(f"mfem-py: estimate: {est.describe()}", file=sys.stderr)
    if why and not force:
        raise _Mistake(f"the run is estimated {why} ({est.describe()}); use a coarser "
                       f"--resolution or a shorter --t-end, or pass --force to run it anyway")


def _execute(recipe, case, out, resume=False, overwrite=False):
    """Run (or resume) into ``out``; returns the exit code."""
    from .checkpoint import CheckpointError
    from .driver import run
    from .flow import FlowError
    from .interrupt import RunInterrupted
    from .outputs import OutputFolderError
    from .progress import Progress
    from .sph.integrator import SimulationDiverged

    try:
        with Progress(case.t_end) as prog:
            res = run(case, recipe["method"], out, prog, write_vtu=not recipe["no_vtu"],
                      overwrite=overwrite, resume=resume,
                      checkpoint_every=recipe["checkpoint_every"], recipe=recipe,
                      **_options(recipe))
    except (OutputFolderError, CheckpointError) as err:
        raise _Mistake(str(err)) from None
    except (FlowError, SimulationDiverged) as err:
        print(f"mfem-py: error: the run stopped: {err}; the outputs so far are in "
              f"{out.resolve()}", file=sys.stderr)
        return 1
    except RunInterrupted as stop:
        print(f"mfem-py: interrupted by {signal.Signals(stop.signum).name} at step {stop.step}, "
              f"t = {stop.t:.6g} s; the outputs and a checkpoint are in {out.resolve()}; "
              f"continue with: mfem-py resume {shlex.quote(str(out))}", file=sys.stderr)
        return stop.exit_code
    _report(case, res, recipe["method"], out)
    return 0


def _resume(args):
    from .checkpoint import FOLDER, CheckpointError, read_info
    out = Path(args.dir)
    if not out.is_dir():
        raise _Mistake(f"{out} is not a folder")
    try:
        info = read_info(out / FOLDER)
    except CheckpointError as err:
        raise _Mistake(str(err)) from None
    recipe = info.get("recipe")
    if not isinstance(recipe, dict) or set(_RECIPE_KEYS) - set(recipe):
        raise _Mistake(f"the checkpoint in {out} holds no command to resume (written by the "
                       f"Python API? resume it with mfem_py.run(case, ..., out, resume=True))")
    return _execute(recipe, _case(recipe), out, resume=True)


def _start(args):
    recipe = _recipe(args)
    case = _case(recipe)
    _check_cost(case, recipe, args.force)
    out = Path(args.out) if args.out else Path("mfem_out") / case.name
    return _execute(recipe, case, out, overwrite=args.overwrite)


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
        with threadpool_limits(1):
            return _resume(args) if args.command == "resume" else _start(args)
    except (_Mistake, ValueError, TypeError) as err:
        if args.verbose >= 2 and not isinstance(err, _Mistake):
            raise
        print(f"mfem-py: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
