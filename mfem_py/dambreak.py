"""The 2-D dam break (Martin & Moyce 1952; Koshizuka & Oka 1996) with MFEM, through the driver.

:func:`run_dam_break` runs :func:`mfem_py.cases.dam_break` with
:func:`mfem_py.driver.run` and records, every step, the dimensionless front
``Z = x_front/a`` against ``T = t sqrt(n² g / a)`` and the residual height
``H = h/(n² a)`` against ``τ = t sqrt(g/a)`` (front: the farthest node of the
main connected fluid body from the wall the column starts at; residual
height: the highest fluid node within 1.5 h of that wall), the alpha-shape
volume, energies and the pressure at probes on the far wall; the driver
writes the outputs (VTU + PVD, snapshots and GIF, CSV series, ``front.png``
against the experiments when ``n² = 2``, ``run.json``).
"""
from __future__ import annotations

import numpy as np

from .cases import dam_break
from .driver import RunResult, package_versions, run
from .reference import compare_with_experiment

__all__ = ["DamBreakResult", "run_dam_break", "dam_break_solver", "dam_break_scales",
           "compare_with_experiment", "package_versions"]

#: The result of a dam-break run (the driver's :class:`~mfem_py.driver.RunResult`).
DamBreakResult = RunResult

_CASE_KEYS = ("column_width", "column_height", "tank_width", "tank_height", "side", "wall",
              "probe_heights")


def dam_break_scales(resolution, column_width, column_height, t_end=None, T_end=3.0, g=9.81):
    """Spacing and dimensionless scales of a dam break.

    Returns ``(h, n2, tscale, t_end)``: ``h = column_width / resolution``,
    ``n2 = column_height / column_width``, ``T = t * tscale`` with
    ``tscale = sqrt(n2 g / a)``, and the end time (s), from ``T_end`` when
    ``t_end`` is None.
    """
    case = dam_break(resolution, column_width, column_height, column_width, T_end=T_end,
                     t_end=t_end, probe_heights=(), g=g)
    return case.h, case.params["n2"], case.probes[0].factor, case.t_end


def _split(kw):
    case_kw = {k: kw.pop(k) for k in _CASE_KEYS if k in kw}
    return case_kw, kw


def dam_break_solver(resolution=20, **options):
    """The dam break's :class:`~mfem_py.flow.FlowSolver`, at rest with its initial pressure.

    Returns ``(solver, tessellation0)`` (the t = 0 tessellation; its
    alpha-shape volume is the reference of the volume change). Case
    parameters (``column_width``, ``wall``, ...) and :class:`FlowConfig`
    options may be given.
    """
    from .flow.run import MFEMSimulation
    case_kw, options = _split(dict(options))
    sim = MFEMSimulation(dam_break(resolution, probe_heights=(), **case_kw), **options)
    return sim.solver, sim.tess0


def run_dam_break(out=None, resolution=20, t_end=None, T_end=3.0, frames=30, write_vtu=True,
                  write_images=True, progress=None, **options):
    """Run the 2-D MFEM dam break and (optionally) write every output into ``out``.

    Parameters
    ----------
    out : path-like, optional
        Output folder (created). ``None``: nothing is written.
    resolution : int
        Nodes across the column width: ``h = column_width / resolution``.
    t_end : float, optional
        End time (s). Default: ``T_end / sqrt(n² g / a)``.
    T_end : float
        End time in ``T`` (3: the front reaches the far wall of the
        Koshizuka & Oka tank).
    frames : int
        Number of output times.
    write_vtu, write_images : bool
    progress : mfem_py.progress.Progress, optional
    **options
        Case parameters of :func:`mfem_py.cases.dam_break` (``column_width``,
        ``column_height``, ``tank_width``, ``tank_height`` (default: twice
        the column height), ``side``, ``wall``, ``probe_heights``) and MFEM
        options (:class:`~mfem_py.flow.FlowConfig` fields, ``pressure_solver``).

    Returns
    -------
    DamBreakResult
    """
    case_kw, options = _split(dict(options))
    case = dam_break(resolution, T_end=T_end, t_end=t_end, frames=frames, **case_kw)
    return run(case, "mfem", out, progress, write_vtu, write_images,
               label=f"MFEM, h = a/{resolution}", **options)
