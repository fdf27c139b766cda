"""2-D dam break (Martin & Moyce 1952; Koshizuka & Oka 1996): run, measure, write outputs.

:func:`run_dam_break` runs the MFEM solver on the dam-break column and
records, every step, the dimensionless front ``Z = x_front/a`` against
``T = t sqrt(n² g / a)`` and the residual height ``H = h/(n² a)`` against
``τ = t sqrt(g/a)`` (DESIGN §3.2; residual height = largest ``y`` of fluid nodes
within 1.5 h of the left wall; front = largest ``x`` of the main connected
fluid body, see :mod:`mfem_py.diagnostics`), the alpha-shape volume, kinetic
and potential energy and the pressure at probe points. With an output folder
it writes

* ``vtu/dam_break_XXXXX.vtu`` + ``vtu/dam_break.pvd`` (ParaView; ids,
  velocity, pressure, flags, the kept elements as polygons),
* ``snapshots/frame_XXX.png`` and ``dam_break.gif`` (pressure colour, free
  surface outline),
* ``timeseries.csv`` (one row per step), ``probes.csv``,
* ``front.png`` — Z(T) and H(τ) against Martin & Moyce (Tables 2 and 6) and
  Koshizuka & Oka,
* ``run.json`` — parameters, package versions and the summary.

Every file is written atomically; the ``.pvd`` is rewritten after every
output step, so a crashed run can still be opened.
"""
from __future__ import annotations

import logging
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .cases import dam_break_state
from .diagnostics import front_position, probe_values, residual_height
from .flow import FlowError, FlowSolver, FluidProperties

logger = logging.getLogger(__name__)

__all__ = ["DamBreakResult", "run_dam_break", "dam_break_solver", "compare_with_experiment", "package_versions",
           "write_outputs", "new_series", "prepare_output"]



def package_versions():
    """Versions of Python and of the packages the results depend on."""
    import importlib.metadata as md
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in ("mfem_py", "numpy", "scipy", "scikit-fem", "pyamg", "meshio", "matplotlib",
                 "triangle"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = None
    return out


@dataclass
class DamBreakResult:
    """Time series and summary of a dam-break run (SI units; T, Z, τ, H dimensionless)."""

    params: dict
    series: dict
    probes: dict
    summary: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)


def dam_break_scales(resolution, column_width, column_height, t_end=None, T_end=3.0, g=9.81):
    """Spacing and dimensionless scales of a dam break (shared by MFEM and SPH).

    Returns
    -------
    spacing : float
        ``column_width / resolution`` (m).
    n2 : float
        ``column_height / column_width``.
    tscale : float
        ``sqrt(n2 g / a)``: ``T = t * tscale``.
    t_end : float
        End time (s), from ``T_end`` when ``t_end`` is None.
    """
    if resolution < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    n2 = column_height / column_width
    tscale = np.sqrt(n2 * g / column_width)
    if t_end is None:
        t_end = T_end / tscale
    if not t_end > 0:
        raise ValueError(f"t_end must be positive, got {t_end}")
    return column_width / resolution, n2, tscale, t_end


def new_series(columns, probe_heights):
    """Empty time-series dict and probe dict (``t`` and one ``p_<y>m`` column per probe)."""
    pro = {"t": []}
    for y in probe_heights:
        pro[f"p_{y:g}m"] = []
    return {c: [] for c in columns}, pro


def prepare_output(out, write_vtu=True, write_images=True):
    """Create the output folder; returns ``(out or None, VTUSeries or None, frame list)``."""
    if out is None:
        return None, None, []
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    vtu = None
    if write_vtu:
        from .io import VTUSeries
        vtu = VTUSeries(out / "vtu", name="dam_break")
    if write_images:
        (out / "snapshots").mkdir(exist_ok=True)
    return out, vtu, []


def compare_with_experiment(T, Z, tau=None, H=None, T_max=3.0):
    """Deviation of a simulated front (and height) from Martin & Moyce (a = 2.25 in).

    The simulated curves are interpolated linearly at the experimental
    times ``0 < T <= T_max`` (Table 2) and ``τ`` within the run (Table 6).

    Returns
    -------
    dict
        ``front_max_lead`` (largest ``Z_sim − Z_exp``), ``front_max_trail``
        (largest ``Z_exp − Z_sim``), ``front_rms``, the same for the height
        (``height_*``), and the number of points used.
    """
    from .data import load_martin_moyce_front, load_martin_moyce_height
    Te, Ze = load_martin_moyce_front()
    sel = (Te > 0) & (Te <= min(T_max, np.max(T)))
    d = np.interp(Te[sel], T, Z) - Ze[sel]
    out = {"front_points": int(sel.sum()),
           "front_max_lead": float(d.max()) if d.size else float("nan"),
           "front_max_trail": float((-d).max()) if d.size else float("nan"),
           "front_rms": float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")}
    if tau is not None:
        te, He = load_martin_moyce_height()
        sel = (te > 0) & (te <= np.max(tau))
        dh = np.interp(te[sel], tau, H) - He[sel]
        out.update({"height_points": int(sel.sum()),
                    "height_max_dev": float(np.abs(dh).max()) if dh.size else float("nan"),
                    "height_rms": float(np.sqrt(np.mean(dh ** 2))) if dh.size else float("nan")})
    return out


def dam_break_solver(resolution=20, column_width=0.146, column_height=0.292, tank_width=0.584,
                     g=9.81, **solver_options):
    """The dam break's :class:`~mfem_py.flow.FlowSolver`, at rest with its initial pressure.

    Water (ρ = 1000 kg/m³, μ = 1e-3 Pa s), ``h = column_width / resolution``,
    the column against the left wall of the tank; what :func:`run_dam_break`
    steps, without its per-step diagnostics (for benchmarks). Returns
    ``(solver, tessellation0)``, the latter the t = 0 tessellation (its
    alpha-shape volume is the reference of the volume change).
    """
    h = dam_break_scales(resolution, column_width, column_height, g=g)[0]
    wall = solver_options.pop("wall", "slip")
    state, walls = dam_break_state(h, column_width, column_height, tank_width, wall=wall)
    fluid = FluidProperties(density=1000.0, viscosity=1.0e-3, gravity=(0.0, -g))
    solver = FlowSolver(state, fluid, h, walls=walls, **solver_options)
    return solver, solver.set_initial_pressure()


def run_dam_break(out=None, resolution=20, t_end=None, T_end=3.0, column_width=0.146,
                  column_height=0.292, tank_width=0.584, probe_heights=(0.01, 0.05, 0.1),
                  frames=30, write_vtu=True, write_images=True, progress=None,
                  **solver_options):
    """Run the 2-D MFEM dam break and (optionally) write every output into ``out``.

    Parameters
    ----------
    out : path-like, optional
        Output folder (created). ``None``: nothing is written.
    resolution : int
        Nodes across the column width: ``h = column_width / resolution``.
    t_end : float, optional
        End time (s). Default: ``T_end / sqrt(2 g / a)``.
    T_end : float
        End time in ``T = t sqrt(n² g / a)`` (3: the front reaches the far
        wall of the Koshizuka & Oka tank).
    column_width, column_height, tank_width : float
        Geometry (m); the default is Koshizuka & Oka's (n² = 2).
    probe_heights : sequence of float
        Heights (m) of pressure probes on the far wall.
    frames : int
        Number of output times (VTU files, PNG frames of the GIF).
    write_vtu, write_images : bool
    progress : mfem_py.progress.Progress, optional
        Progress reporter; ``None`` logs only.
    **solver_options
        Passed to :class:`~mfem_py.flow.FlowSolver` (``wall``, ``theta``,
        ``stabilization``, ``cfl``, ``dt_max``, ``alpha``, ...).

    Returns
    -------
    DamBreakResult
    """
    g = 9.81
    a = column_width
    h, n2, tscale, t_end = dam_break_scales(resolution, column_width, column_height, t_end,
                                            T_end, g)
    solver, tess0 = dam_break_solver(resolution, column_width, column_height, tank_width,
                                     g=g, **solver_options)
    state, fluid = solver.state, solver.fluid
    V0 = tess0.volume
    probes = np.array([[tank_width, y] for y in probe_heights], float)
    params = {"method": "mfem", "resolution": resolution, "h": h, "a": a,
              "column_height": column_height, "tank_width": tank_width, "t_end": t_end,
              "n_fluid": int(state.fluid.sum()), "n_wall": int(state.is_wall.sum()),
              "density": fluid.density, "viscosity": fluid.viscosity, "gravity": list(fluid.gravity),
              "probe_heights": list(probe_heights),
              **{k: getattr(solver.config, k) for k in ("alpha", "theta", "stabilization", "cfl",
                                                        "dt_max")},
              "wall": solver.walls.describe()[0]["condition"].lower(), "versions": package_versions(),
              "command": " ".join(sys.argv)}
    cols = ["step", "t", "dt", "T", "Z", "tau", "H", "volume", "volume_change_pct",
            "kinetic_energy", "potential_energy", "max_speed", "n_fluid", "cg_iterations",
            "halvings", "removed", "wall_corrections"]
    series, pro = new_series(cols, probe_heights)
    out, vtu, frame_paths = prepare_output(out, write_vtu, write_images)
    out_times = np.linspace(0.0, t_end, max(int(frames), 1) + 1)
    next_out = [0]
    p_ref = fluid.density * g * column_height

    def record(sol, rec):
        s = sol.state
        T = sol.t * tscale
        xf = front_position(s.x, s.fluid, h)
        yr = residual_height(s.x, s.fluid, h, band=1.5)
        for c, v in (("step", rec.step), ("t", sol.t), ("dt", rec.dt), ("T", T),
                     ("Z", xf / a), ("tau", sol.t * np.sqrt(g / a)),
                     ("H", yr / (n2 * a)), ("volume", rec.volume),
                     ("volume_change_pct", 100 * (rec.volume / V0 - 1)),
                     ("kinetic_energy", rec.kinetic_energy),
                     ("potential_energy", rec.potential_energy), ("max_speed", rec.max_speed),
                     ("n_fluid", rec.n_fluid), ("cg_iterations", rec.cg_iterations),
                     ("halvings", rec.halvings), ("removed", sol.counters.removed),
                     ("wall_corrections", sol.counters.wall_corrections)):
            series[c].append(v)
        pv = probe_values(s.x, s.p, probes, 2 * h)
        pro["t"].append(sol.t)
        for y, v in zip(probe_heights, pv):
            pro[f"p_{y:g}m"].append(float(v))
        if progress is not None:
            progress.update(rec.step, sol.t, rec.dt, rec.n_nodes, rec.volume / V0 - 1, Z=xf / a)
        while next_out[0] < len(out_times) and sol.t >= out_times[next_out[0]] - 1e-12:
            write_frame(sol, next_out[0])
            next_out[0] += 1

    def write_frame(sol, k):
        if vtu is None and (out is None or not write_images):
            return
        s = sol.state
        tess = sol.tessellation
        if tess is None or len(tess.points) != len(s.x):
            tess = sol.tessellate()
        if vtu is not None:
            vtu.write(sol.t, s.x, cells=tess.polygons(),
                      point_data={"velocity": s.v, "pressure": s.p, "is_wall": s.is_wall,
                                  "free_surface": tess.free_surface, "isolated": tess.isolated},
                      ids=s.ids)
        if out is not None and write_images:
            from .plot import plot_snapshot
            path = out / "snapshots" / f"frame_{k:03d}.png"
            plot_snapshot(path, s.x, s.p, s.fluid, boundary_edges=tess.free_surface_facets,
                          tank=(0.0, tank_width, 0.0, column_height), t=sol.t, vmin=0.0,
                          vmax=p_ref, figsize=(8.0, 3.6), dpi=90)
            frame_paths.append(path)

    t0, c0 = time.perf_counter(), time.process_time()
    write_frame(solver, 0)
    next_out[0] = 1
    error = None
    # One BLAS thread: the dense work is many tiny matrices, and threaded
    # OpenBLAS made them up to 100x slower on a loaded 2-core machine.
    from threadpoolctl import threadpool_limits
    try:
        with threadpool_limits(1):
            solver.run(t_end, callback=record)
    except FlowError as err:  # keep everything written so far, report, re-raise below
        error = err
        logger.error("dam break stopped: %s", err)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    arr = {k: np.asarray(v) for k, v in series.items()}
    summary = {"steps": solver.step_count, "t": solver.t, "wall_s": wall, "cpu_s": cpu,
               "volume_change_pct_end": float(arr["volume_change_pct"][-1]) if len(arr["t"]) else 0.0,
               "max_abs_volume_change_pct": float(np.max(np.abs(arr["volume_change_pct"]), initial=0)),
               "removed_nodes": solver.counters.removed, "wall_corrections": solver.counters.wall_corrections,
               "merged_nodes": solver.counters.merged, "timings": dict(solver.timings),
               "error": None if error is None else str(error)}
    if len(arr["t"]):
        summary.update(compare_with_experiment(np.r_[0.0, arr["T"]], np.r_[1.0, arr["Z"]],
                                               np.r_[0.0, arr["tau"]], np.r_[1.0, arr["H"]],
                                               T_max=3.0))
    res = DamBreakResult(params, {k: list(v) for k, v in series.items()}, pro, summary)
    if out is not None:
        write_outputs(res, out, frame_paths)
    if error is not None:
        raise error
    return res


def write_outputs(res, out, frame_paths, label=None, initial=(1.0, 1.0)):
    """Write ``timeseries.csv``, ``probes.csv``, ``front.png``, the GIF and ``run.json``.

    Shared by the MFEM and SPH dam-break drivers. ``label`` names the curve
    (default: method and resolution); ``initial`` is the ``(Z, H)`` prepended
    at ``T = 0`` (``None`` when the series already starts at ``t = 0``).
    """
    from .io import write_csv, write_json
    from .plot import make_gif, plot_front_comparison, save_figure
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = {}
    write_csv(out / "timeseries.csv", res.series)
    files["timeseries"] = str(out / "timeseries.csv")
    write_csv(out / "probes.csv", res.probes)
    files["probes"] = str(out / "probes.csv")
    s = res.series
    if label is None:
        label = f"{res.params.get('method', 'mfem').upper()}, h = a/{res.params['resolution']}"
    T, Z, tau, H = (np.asarray(s[k], float) for k in ("T", "Z", "tau", "H"))
    if initial is not None:
        T, Z = np.r_[0.0, T], np.r_[initial[0], Z]
        tau, H = np.r_[0.0, tau], np.r_[initial[1], H]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    plot_front_comparison(ax[0], {label: (T, Z)}, kind="front", xlim=(0, 3.5))
    plot_front_comparison(ax[1], {label: (tau, H)}, kind="height")
    fig.tight_layout()
    save_figure(fig, out / "front.png")
    plt.close(fig)
    files["front_plot"] = str(out / "front.png")
    if frame_paths:
        make_gif(frame_paths, out / "dam_break.gif", fps=8)
        files["gif"] = str(out / "dam_break.gif")
    if (out / "vtu" / "dam_break.pvd").exists():
        files["pvd"] = str(out / "vtu" / "dam_break.pvd")
    res.files = files
    write_json(out / "run.json", {"params": res.params, "summary": res.summary, "files": files})
    logger.info("dam break outputs written to %s", out)
