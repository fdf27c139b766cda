"""Time-step limits and the staggered leapfrog used by :class:`WCSPH`.

Time step (Monaghan 1994)
    dt = min( C_cfl h / (c_max + |v|_max),  C_f sqrt(h / |f|_max) ),
    C_cfl = C_f = 0.25, with ``c_max`` the largest local sound speed and
    ``|f|_max`` the largest acceleration of a fluid particle. Both are at most
    the lecture's ``0.25 h / c0`` and ``0.25 sqrt(h / |f|max)``.

Leapfrog (staggered, one rate evaluation per step; exact for a constant
acceleration, and within 1 % in energy over 0.3 s of inviscid sloshing, see
tests/test_sph_integrator.py)
    Positions and densities live on integer levels, velocities on half levels:
    a^n    = a(r^n, rho^n; v^n ~ v^{n-1/2} + dt_{n-1}/2 a^{n-1} in the viscosity)
    v^{n+1/2} = v^{n-1/2} + (dt_{n-1} + dt_n)/2 a^n       (v^{1/2} = v^0 + dt_0/2 a^0)
    r^{n+1} = r^n + dt_n (v^{n+1/2} + eps X(r^n, v^{n+1/2}))    (X: XSPH sum)
    rho^{n+1} = rho^n + dt_n drho/dt(r^n, v^{n+1/2})
    The density is advanced with the positions, not with the velocities:
    updating it at the half level (a kick-drift-kick that lags rho by dt/2
    behind r) made a hydrostatic tank unstable at C_cfl = 0.25 (measured).
    Reported velocities are synchronised, v^n = v^{n+1/2} - dt_n/2 a^n.
"""
from __future__ import annotations

import numpy as np

__all__ = ["SimulationDiverged", "stable_time_step", "check_state"]


class SimulationDiverged(FloatingPointError):
    """The particle state became non-finite or non-physical."""


def stable_time_step(h, c_max, v_max, f_max, cfl=0.25, force_factor=0.25):
    """Largest step allowed by the CFL and force conditions (s).

    Parameters
    ----------
    h : float
        Smoothing length (m).
    c_max, v_max : float
        Largest sound speed and particle speed (m/s).
    f_max : float
        Largest acceleration (m/s^2).
    """
    dt = cfl * h / (c_max + v_max)
    if f_max > 0:
        dt = min(dt, force_factor * np.sqrt(h / f_max))
    return dt


def check_state(step, t, x, v, rho):
    """Raise :class:`SimulationDiverged` naming the step and time if the state is bad."""
    bad = []
    if not np.isfinite(x).all():
        bad.append(f"{int((~np.isfinite(x)).any(axis=1).sum())} non-finite positions")
    if not np.isfinite(v).all():
        bad.append(f"{int((~np.isfinite(v)).any(axis=1).sum())} non-finite velocities")
    if not np.isfinite(rho).all():
        bad.append(f"{int((~np.isfinite(rho)).sum())} non-finite densities")
    elif (rho <= 0).any():
        bad.append(f"{int((rho <= 0).sum())} non-positive densities")
    if bad:
        raise SimulationDiverged(
            f"SPH state diverged at step {step}, t = {t:.6g} s: " + ", ".join(bad)
            + " (reduce the time step factors, raise the artificial viscosity "
              "or check the wall set-up)")
