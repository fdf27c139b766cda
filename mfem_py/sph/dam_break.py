"""The SPH 2-D dam break (Koshizuka & Oka geometry by default), through the driver.

:func:`run_sph_dam_break` is the SPH counterpart of
:func:`mfem_py.dambreak.run_dam_break`: the same case
(:func:`mfem_py.cases.dam_break`), diagnostics and output files. Fluid
particles sit on cell centres of the column; front and residual height are
reported ``dx/2`` beyond the outermost particle (a particle stands for its
cell), so ``Z(0) = 1`` and ``H(0) = 1`` as for the MFEM node lattice that
includes its edges.
"""
from __future__ import annotations

from ..cases import dam_break
from ..driver import run

__all__ = ["dam_break_solver", "run_sph_dam_break", "DEFAULT_PROBE_HEIGHTS"]

#: Default pressure probes on the far wall (m), as for MFEM.
DEFAULT_PROBE_HEIGHTS = (0.01, 0.05, 0.1)

_CASE_KEYS = ("column_width", "column_height", "tank_width", "tank_height", "side",
              "probe_heights")


def dam_break_solver(dx=0.146 / 20, h_over_dx=1.3, wall="fixed", column_width=0.146,
                     column_height=0.292, tank_width=0.584, tank_height=None, layers=3,
                     **options):
    """A :class:`~mfem_py.sph.WCSPH` for the dam break at spacing ``dx``, at rest, hydrostatic.

    ``c0 = 10 sqrt(2 g column_height)`` unless given; other keywords go to
    :class:`~mfem_py.sph.WCSPH`.
    """
    from dataclasses import replace

    from .run import SPHSimulation
    if not (isinstance(dx, (int, float)) and dx > 0):
        raise ValueError(f"particle spacing dx must be positive, got {dx}")
    case = dam_break(2, column_width, column_height, tank_width, tank_height, probe_heights=())
    return SPHSimulation(replace(case, h=float(dx)), wall, h_over_dx, layers, **options).solver


def run_sph_dam_break(out=None, resolution=20, t_end=None, T_end=3.0, wall="fixed",
                      h_over_dx=1.3, frames=30, write_vtu=True, write_images=True,
                      progress=None, layers=3, sample_dt=5.0e-4, **options):
    """Run the 2-D SPH dam break and (optionally) write the driver's outputs.

    Parameters
    ----------
    out : path-like, optional
    resolution : int
        Particles across the column width: ``dx = column_width / resolution``.
    t_end, T_end : float
        End time (s), or in ``T = t sqrt(n² g / a)``.
    wall : {"fixed", "repulsive", "reflection"}
        SPH wall model.
    h_over_dx : float
    frames : int
    write_vtu, write_images : bool
    progress : mfem_py.progress.Progress, optional
    layers : int
        Layers of fixed wall particles.
    sample_dt : float
        Interval of the recorded rows (s); 0 records every step.
    **options
        Case parameters of :func:`mfem_py.cases.dam_break` and
        :class:`~mfem_py.sph.WCSPH` options.

    Returns
    -------
    mfem_py.driver.RunResult
    """
    case_kw = {k: options.pop(k) for k in _CASE_KEYS if k in options}
    case = dam_break(resolution, T_end=T_end, t_end=t_end, frames=frames, **case_kw)
    return run(case, "sph", out, progress, write_vtu, write_images,
               label=f"SPH ({wall} walls), dx = a/{resolution}", wall=wall,
               h_over_dx=h_over_dx, layers=layers, sample_dt=sample_dt, **options)
