"""One driver for every case and both methods: run, record, compare, write.

:func:`run` builds the case's :class:`Simulation` for the method
(:data:`METHODS`), steps it to the case's end time, records every row the
simulation reports (its own quantities, the case's probes) and, with an
output folder, writes

* ``vtu/<name>_XXXXX.vtu`` + ``vtu/<name>.pvd`` (ParaView; each frame with
  the tessellation of the positions it shows),
* ``snapshots/frame_XXX.png`` and ``<name>.gif``,
* ``timeseries.csv`` (the rows), ``probes.csv`` (pressure probes, Pa),
* the comparison plots of the case's experimental reference, if it has one
  (``front.png`` for the n² = 2 dam break; ``pressure.png``, ``levels.png``
  for Lobovský's tank),
* ``run.json``: case, method parameters, package versions and the summary.

Every file is written atomically; the ``.pvd`` is rewritten after every
frame, and a failed run keeps what it wrote and reports the error.

A :class:`Simulation` is what a method offers the driver: ``t``,
``step_count``, ``spacing``, ``cell_offset``, ``advance(t_end) -> row or
None``, ``fluid_points()``, ``pressure_at(points)``, ``water_level(x)``,
``frame()``, ``summary()``, ``params()``, the exception types ``errors`` it
stops with, and ``records_initial`` (whether the t = 0 row is recorded).
"""
from __future__ import annotations

import importlib
import logging
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .reference import NO_REFERENCE, reference_for

logger = logging.getLogger(__name__)

__all__ = ["run", "RunResult", "Simulation", "METHODS", "make_simulation", "package_versions"]

#: Methods by name: the module and class of their :class:`Simulation`.
METHODS = {"mfem": "mfem_py.flow.run:MFEMSimulation", "sph": "mfem_py.sph.run:SPHSimulation"}


class Simulation:
    """Base of a method's running case (the protocol is in the module docstring).

    Subclasses set ``self.solver``, whose ``t`` and ``step_count`` are the
    simulation's.
    """

    records_initial = False

    @property
    def t(self):
        """Simulated time (s)."""
        return self.solver.t

    @property
    def step_count(self):
        """Steps taken."""
        return self.solver.step_count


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
class RunResult:
    """Time series and summary of a run (SI units; dimensionless columns as the case defines)."""

    params: dict
    series: dict
    probes: dict
    summary: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)


def make_simulation(case, method="mfem", **options):
    """The :class:`Simulation` of ``case`` for ``method`` (a key of :data:`METHODS`)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    module, cls = METHODS[method].split(":")
    return getattr(importlib.import_module(module), cls)(case, **options)


class _Recorder:
    """The rows of a run: ``step, t, dt``, the case's probes, then the method's quantities."""

    def __init__(self, case, sim):
        self.case, self.sim = case, sim
        self.series = {}
        self.probes = {"t": [], **{p.name: [] for p in case.pressure_probes}}
        self.initial = {p.name: p.measure(sim) for p in case.probes}

    def record(self, row):
        sim = self.sim
        full = {"step": sim.step_count, "t": sim.t, "dt": row.pop("dt")}
        full.update({p.name: p.measure(sim) for p in self.case.probes})
        full.update(row)
        for k, v in full.items():
            self.series.setdefault(k, []).append(v)
        self.probes["t"].append(sim.t)
        for p in self.case.pressure_probes:
            self.probes[p.name].append(p.measure(sim))
        return full

    def from_zero(self):
        """The series with the t = 0 probe values first (for the comparisons)."""
        s = {k: list(v) for k, v in self.series.items()}
        if s.get("t") and s["t"][0] > 0:
            for k in s:
                s[k].insert(0, self.initial.get(k, 0.0))
        return s


class _Frames:
    """The frames of a run: VTU + PVD and PNG snapshots at the case's output times."""

    def __init__(self, case, out, write_vtu, write_images):
        self.case, self.out, self.images = case, out, write_images and out is not None
        self.paths = []
        self.vtu = None
        if out is not None and write_vtu:
            from .io import VTUSeries
            self.vtu = VTUSeries(out / "vtu", name=case.name)
        if self.images:
            (out / "snapshots").mkdir(parents=True, exist_ok=True)
        self.times = np.linspace(0.0, case.t_end, int(case.frames) + 1)
        self.next = 0
        g = float(np.linalg.norm(case.fluid.gravity))
        depth = max(float(r.bounds[1][-1] - r.bounds[0][-1]) for r in case.regions)
        self.p_ref = case.fluid.density * g * depth

    def due(self, sim):
        """Write the frames whose output time the simulation has reached."""
        while self.next < len(self.times) and sim.t >= self.times[self.next] - 1e-12:
            self.write(sim, self.next)
            self.next += 1

    def write(self, sim, k):
        if self.vtu is None and not self.images:
            return
        f = sim.frame()
        if self.vtu is not None:
            self.vtu.write(sim.t, f["points"], cells=f["cells"], point_data=f["point_data"],
                           ids=f["ids"])
        if self.images:
            from .plot import plot_snapshot
            path = self.out / "snapshots" / f"frame_{k:03d}.png"
            plot_snapshot(path, f["points"], f["pressure"], f["fluid"],
                          boundary_edges=f["edges"], tank=self.case.extent, t=sim.t, vmin=0.0,
                          vmax=self.p_ref, figsize=(8.0, 3.6), dpi=90, title=f.get("title"))
            self.paths.append(path)


def _loop(sim, case, recorder, frames, progress, callback=None):
    """Step to the end time; returns the error a method stopped with (or None)."""
    from threadpoolctl import threadpool_limits
    try:
        # One BLAS thread: the dense work is many tiny matrices, which threaded
        # BLAS slows down on a loaded machine.
        with threadpool_limits(1):
            while sim.t < case.t_end * (1 - 1e-12):
                row = sim.advance(case.t_end)
                if row is not None:
                    full = recorder.record(row)
                    if callback is not None:
                        callback(sim, full)
                    if progress is not None:
                        extra = {"Z": full["Z"]} if "Z" in full else {}
                        progress.update(sim.step_count, sim.t, full["dt"], full["n_fluid"],
                                        full["volume_change_pct"] / 100, **extra)
                frames.due(sim)
    except sim.errors as err:  # keep what was written; the caller re-raises
        logger.error("%s run of %s stopped: %s", sim.method, case.name, err)
        return err
    return None


def _summary(sim, recorder, wall, cpu, error):
    s = {k: np.asarray(v, float) for k, v in recorder.series.items() if k != "step"}
    dv = s.get("volume_change_pct", np.zeros(0))
    out = {"steps": sim.step_count, "t": float(sim.t), "wall_s": wall, "cpu_s": cpu,
           "volume_change_pct_end": float(dv[-1]) if dv.size else 0.0,
           "max_abs_volume_change_pct": float(np.max(np.abs(dv), initial=0.0)),
           **sim.summary(), "error": None if error is None else str(error)}
    if "mass_change_pct" in s:
        out["mass_change_pct_max"] = float(np.max(np.abs(s["mass_change_pct"]), initial=0.0))
    if "max_density_dev_pct" in s:
        out["max_density_dev_pct"] = float(np.max(s["max_density_dev_pct"], initial=0.0))
    return out


def _params(case, sim, method):
    g = case.geometry
    return {"method": method, "case": case.describe(), "h": case.h, "t_end": case.t_end,
            "resolution": case.params.get("resolution"), "a": g.get("column_width"),
            "column_height": g.get("column_height"), "tank_width": g.get("tank_width"),
            "density": case.fluid.density, "viscosity": case.fluid.viscosity,
            "gravity": list(case.fluid.gravity),
            "probe_heights": [p.point[-1] for p in case.pressure_probes],
            "wall": case.walls.describe()[0]["condition"].lower(), **sim.params(),
            "versions": package_versions(), "command": " ".join(sys.argv)}


def run(case, method="mfem", out=None, progress=None, write_vtu=True, write_images=True,
        label=None, callback=None, **options):
    """Run ``case`` with ``method`` and (optionally) write every output into ``out``.

    Parameters
    ----------
    case : Case
    method : {"mfem", "sph"}
    out : path-like, optional
        Output folder (created); ``None`` writes nothing.
    progress : mfem_py.progress.Progress, optional
    write_vtu, write_images : bool
    label : str, optional
        Curve label of the plots (default: method and spacing).
    callback : callable, optional
        ``callback(sim, row)`` after every recorded row.
    **options
        The method's options (:class:`~mfem_py.flow.run.MFEMSimulation`,
        :class:`~mfem_py.sph.run.SPHSimulation`).

    Returns
    -------
    RunResult
        ``summary`` holds the comparison with the case's experimental
        reference, or ``reference: "no reference data for this geometry"``.

    Raises
    ------
    The method's error (FlowError, SimulationDiverged)
        After writing the outputs gathered so far.
    """
    sim = make_simulation(case, method, **options)
    params = _params(case, sim, method)  # at the start: node counts of the initial state
    out = None if out is None else Path(out)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    recorder = _Recorder(case, sim)
    frames = _Frames(case, out, write_vtu, write_images)
    t0, c0 = time.perf_counter(), time.process_time()
    if sim.records_initial:
        recorder.record(sim.row())
    frames.due(sim)
    error = _loop(sim, case, recorder, frames, progress, callback)
    summary = _summary(sim, recorder, time.perf_counter() - t0, time.process_time() - c0, error)
    ref = reference_for(case)
    res = RunResult(params, recorder.series, recorder.probes, summary)
    if label is None:
        label = f"{method.upper()}, h = {case.h:.4g} m"
    if ref is None:
        summary["reference"] = NO_REFERENCE
    elif recorder.series.get("t"):
        summary["reference"] = ref.name
        summary.update(_compare(ref, recorder))
    if out is not None:
        _write_outputs(res, out, frames.paths, ref, recorder, label, case.name)
    if error is not None:
        raise error
    return res


def _compare(ref, recorder):
    from .reference import DamBreakReference
    if isinstance(ref, DamBreakReference):
        return ref.compare(recorder.from_zero())
    return ref.compare(recorder.from_zero(), recorder.probes)


def _write_outputs(res, out, frame_paths, ref, recorder, label, name):
    """``timeseries.csv``, ``probes.csv``, the reference plots, the GIF and ``run.json``."""
    from .io import write_csv, write_json
    from .plot import make_gif
    from .reference import DamBreakReference
    files = {}
    write_csv(out / "timeseries.csv", res.series)
    files["timeseries"] = str(out / "timeseries.csv")
    write_csv(out / "probes.csv", res.probes)
    files["probes"] = str(out / "probes.csv")
    if ref is not None and res.series.get("t"):
        if isinstance(ref, DamBreakReference):
            files["front_plot"] = str(ref.plot(out, recorder.from_zero(), label))
        else:
            files.update({k: str(v) for k, v in
                          ref.plot(out, recorder.from_zero(), res.probes, label).items()})
    if frame_paths:
        make_gif(frame_paths, out / f"{name}.gif", fps=8)
        files["gif"] = str(out / f"{name}.gif")
    if (out / "vtu" / f"{name}.pvd").exists():
        files["pvd"] = str(out / "vtu" / f"{name}.pvd")
    res.files = files
    write_json(out / "run.json", {"params": res.params, "summary": res.summary, "files": files})
    logger.info("outputs written to %s", out)
