"""Weakly-compressible SPH equations (the lecture's formulation).

Pair notation: for a pair ``(i, j)`` the separation is
``r_ij = r_i - r_j``, ``W_ij = W(|r_ij|, h)`` and
``gW = grad_i W_ij`` (so ``grad_j W_ji = -gW``). All sums run over pairs
listed once and are scattered to both particles with ``numpy.bincount``.

Equation of state (Tait, Monaghan 1994; Batchelor 1967)
    p = B ((rho / rho0)^gamma - 1),   B = c0^2 rho0 / gamma,   gamma = 7,
    c0 = 10 sqrt(2 g H) by default (Mach ~ 0.1, density variation ~1 %).

Continuity
    alt. I  (the lecture, as written):  d rho_i/dt = - sum_j m_j (rho_i/rho_j) v_j . gW
            not Galilean invariant: a uniform translation v changes rho_i by
            -rho_i v . sum_j (m_j/rho_j) gW, nonzero where the support is cut
            (free surfaces);
    alt. II (default):  d rho_i/dt = sum_j m_j (v_i - v_j) . gW;
    "volume" (multi-density, Colagrossi & Landrini 2003):
            d rho_i/dt = rho_i sum_j (m_j/rho_j) (v_i - v_j) . gW.

Momentum (symmetric)
    d v_i/dt = - sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) gW + g

Artificial viscosity (Monaghan 1992)
    Pi_ij = (-alpha cbar_ij mu_ij + beta mu_ij^2) / rhobar_ij  if v_ij . r_ij < 0,
    else 0;  mu_ij = h v_ij . r_ij / (r_ij^2 + 0.01 h^2).
    Defaults here: alpha = 0.1, beta = 0 (free-surface water, Monaghan 1994
    used alpha ~ 0.01-0.1 and beta = 0 for these low-Mach flows).

XSPH (Monaghan 1989)
    d r_i/dt = v_i + eps sum_j m_j (v_j - v_i) / rhobar_ij W_ij,  0 <= eps <= 1.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .kernels import SUPPORT, cubic_spline, cubic_spline_gradient

__all__ = [
    "default_sound_speed", "tait_B", "tait_pressure", "tait_density",
    "sound_speed", "tait_internal_energy", "continuity_rate", "momentum_rate",
    "artificial_viscosity", "xsph_correction", "interpolate", "interpolate_gradient",
    "CONTINUITY_FORMS",
]

CONTINUITY_FORMS = ("I", "II", "volume")


def default_sound_speed(H, g=9.81):
    """Numerical sound speed ``c0 = 10 sqrt(2 g H)`` (m/s) for water depth ``H``."""
    if H <= 0:
        raise ValueError(f"depth H must be positive, got {H}")
    return 10.0 * np.sqrt(2.0 * abs(g) * H)


def tait_B(c0, rho0, gamma=7.0):
    """Tait stiffness ``B = c0^2 rho0 / gamma`` (Pa)."""
    return np.asarray(c0, float) ** 2 * np.asarray(rho0, float) / gamma


def tait_pressure(rho, rho0, c0, gamma=7.0):
    """Tait equation of state ``p = B ((rho/rho0)^gamma - 1)`` (Pa)."""
    rho = np.asarray(rho, float)
    return tait_B(c0, rho0, gamma) * ((rho / rho0) ** gamma - 1.0)


def tait_density(p, rho0, c0, gamma=7.0):
    """Inverse of :func:`tait_pressure`: ``rho = rho0 (1 + p/B)^(1/gamma)``."""
    x = 1.0 + np.asarray(p, float) / tait_B(c0, rho0, gamma)
    if np.any(x <= 0):
        raise ValueError("pressure below -B: no density satisfies the Tait equation")
    return rho0 * x ** (1.0 / gamma)


def sound_speed(rho, rho0, c0, gamma=7.0):
    """Local sound speed ``c = c0 (rho/rho0)^((gamma-1)/2)`` (m/s)."""
    return c0 * (np.asarray(rho, float) / rho0) ** (0.5 * (gamma - 1.0))


def tait_internal_energy(rho, rho0, c0, gamma=7.0):
    """Elastic energy per unit mass ``e = int_rho0^rho p/rho'^2 d rho'`` (J/kg).

    ``e = (B/rho0) (x^(gamma-1)/(gamma-1) + 1/x - gamma/(gamma-1))``, ``x = rho/rho0``.
    """
    x = np.asarray(rho, float) / rho0
    return tait_B(c0, rho0, gamma) / rho0 * (x ** (gamma - 1) / (gamma - 1) + 1.0 / x
                                             - gamma / (gamma - 1))


def _scatter(i, j, wi, wj, n):
    """Return ``sum over pairs`` of ``wi`` into ``i`` plus ``wj`` into ``j``."""
    return np.bincount(i, wi, minlength=n) + np.bincount(j, wj, minlength=n)


def continuity_rate(i, j, gW, v, rho, m, form="II"):
    """Density rate d rho/dt per particle from pair data.

    Parameters
    ----------
    i, j : ndarray of intp, shape (n_pairs,)
    gW : ndarray, shape (n_pairs, dim)
        ``grad_i W(r_i - r_j)``.
    v : ndarray, shape (N, dim)
    rho, m : ndarray, shape (N,)
    form : {"I", "II", "volume"}
        See the module docstring.
    """
    n = len(rho)
    if form == "II":
        vg = np.einsum("ij,ij->i", v[i] - v[j], gW)
        return _scatter(i, j, m[j] * vg, m[i] * vg, n)
    if form == "I":
        vj = np.einsum("ij,ij->i", v[j], gW)
        vi = np.einsum("ij,ij->i", v[i], gW)
        # i: -m_j rho_i/rho_j v_j.gW ; j: -m_i rho_j/rho_i v_i.grad_j W_ji = + ... v_i.gW
        return _scatter(i, j, -m[j] * rho[i] / rho[j] * vj, m[i] * rho[j] / rho[i] * vi, n)
    if form == "volume":
        vg = np.einsum("ij,ij->i", v[i] - v[j], gW)
        return rho * _scatter(i, j, m[j] / rho[j] * vg, m[i] / rho[i] * vg, n)
    raise ValueError(f"continuity form must be one of {CONTINUITY_FORMS}, got {form!r}")


def artificial_viscosity(dx, dv, r2, rhobar, cbar, h, alpha=0.1, beta=0.0):
    """Monaghan (1992) artificial viscosity ``Pi_ij`` per pair (m^5/(kg s^2)).

    Parameters
    ----------
    dx, dv : ndarray, shape (n_pairs, dim)
        ``r_i - r_j`` and ``v_i - v_j``.
    r2 : ndarray, shape (n_pairs,)
        ``|r_i - r_j|^2``.
    rhobar, cbar : ndarray, shape (n_pairs,)
        Pair mean density and sound speed.
    """
    vr = np.einsum("ij,ij->i", dv, dx)
    mu = h * np.minimum(vr, 0.0) / (r2 + 0.01 * h * h)
    return (-alpha * cbar * mu + beta * mu * mu) / rhobar


def momentum_rate(i, j, gW, p, rho, m, Pi=None, form="symmetric"):
    """Pressure (+ viscous) acceleration (m/s^2), shape (N, dim).

    ``form="symmetric"`` (the lecture):
    ``a_i = - sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) grad_i W_ij``.
    ``form="volume"`` (multi-density, Colagrossi & Landrini 2003):
    ``a_i = - sum_j m_j ((p_i + p_j)/(rho_i rho_j) + Pi_ij) grad_i W_ij``;
    a constant pressure exerts no force where the particle volumes
    ``m/rho`` are uniform, even across a density jump, whereas the symmetric
    form leaves a spurious interface force ~ p (1/rho_1 - 1/rho_2)/h there.
    Both conserve linear momentum.
    """
    n = len(rho)
    if form == "symmetric":
        pr = p / rho**2
        c = pr[i] + pr[j]
    elif form == "volume":
        c = (p[i] + p[j]) / (rho[i] * rho[j])
    else:
        raise ValueError(f"momentum form must be 'symmetric' or 'volume', got {form!r}")
    if Pi is not None:
        c = c + Pi
    a = np.empty((n, gW.shape[1]))
    for d in range(gW.shape[1]):
        f = c * gW[:, d]
        a[:, d] = _scatter(i, j, -m[j] * f, m[i] * f, n)
    return a


def xsph_correction(i, j, W, v, rho, m):
    """XSPH sum ``sum_j m_j (v_j - v_i)/rhobar_ij W_ij`` (m/s), shape (N, dim)."""
    n = len(rho)
    f = W / (0.5 * (rho[i] + rho[j]))
    out = np.empty_like(v)
    for d in range(v.shape[1]):
        dvd = (v[j, d] - v[i, d]) * f
        out[:, d] = _scatter(i, j, m[j] * dvd, -m[i] * dvd, n)
    return out


def _point_pairs(points, x, h):
    points = np.atleast_2d(np.asarray(points, float))
    x = np.asarray(x, float)
    if points.shape[1] != x.shape[1]:
        raise ValueError("points and particle positions differ in dimension")
    if h <= 0:
        raise ValueError(f"smoothing length h must be positive, got {h}")
    s = cKDTree(points).sparse_distance_matrix(cKDTree(x), SUPPORT * h, output_type="ndarray")
    return points, s["i"].astype(np.intp), s["j"].astype(np.intp), s["v"]


def interpolate(points, x, m, rho, A, h, normalize=False):
    """SPH interpolant ``A_S(r) = sum_j m_j A_j / rho_j W(r - r_j, h)``.

    Parameters
    ----------
    points : ndarray, shape (P, dim)
        Where to evaluate.
    x : ndarray, shape (N, dim)
        Particle positions.
    m, rho : ndarray, shape (N,)
    A : ndarray, shape (N,) or (N, k)
        Particle values.
    h : float
        Smoothing length.
    normalize : bool
        Divide by ``sum_j m_j/rho_j W`` (Shepard), which removes the
        kernel-truncation error next to walls and free surfaces.

    Returns
    -------
    A_S : ndarray, shape (P,) or (P, k)
        NaN where no particle is within ``2 h`` and ``normalize`` is set.
    """
    points, p, q, r = _point_pairs(points, x, h)
    A = np.asarray(A, float)
    w = m[q] / rho[q] * cubic_spline(r, h, x.shape[1])
    cols = A.reshape(len(A), -1)
    out = np.stack([np.bincount(p, w * cols[q, k], minlength=len(points))
                    for k in range(cols.shape[1])], axis=1)
    if normalize:
        s = np.bincount(p, w, minlength=len(points))
        with np.errstate(invalid="ignore", divide="ignore"):
            out = out / np.where(s > 0, s, np.nan)[:, None]
    return out.reshape((len(points),) + A.shape[1:])


def interpolate_gradient(points, x, m, rho, A, h, form="difference"):
    """SPH gradient of a scalar field at arbitrary points, shape (P, dim).

    ``form="standard"``: ``grad A = sum_j m_j A_j/rho_j grad W(r - r_j)``.
    ``form="difference"`` (the lecture's higher-accuracy form
    ``rho grad A = grad(rho A) - A grad rho``):
    ``grad A = [sum_j m_j A_j grad W - A_S sum_j m_j grad W] / rho_S``, with
    ``rho_S = sum_j m_j W`` and ``A_S`` the Shepard-normalised interpolant; exact for constant
    ``A`` and free of the kernel-truncation term at boundaries to leading order.
    """
    points, p, q, r = _point_pairs(points, x, h)
    A = np.asarray(A, float)
    g = cubic_spline_gradient(points[p] - x[q], h, r)
    P, dim = len(points), x.shape[1]
    if form == "standard":
        c = m[q] * A[q] / rho[q]
        return np.stack([np.bincount(p, c * g[:, d], minlength=P) for d in range(dim)], 1)
    if form != "difference":
        raise ValueError(f"form must be 'standard' or 'difference', got {form!r}")
    W = cubic_spline(r, h, dim)
    rho_s = np.bincount(p, m[q] * W, minlength=P)
    vol = np.bincount(p, m[q] / rho[q] * W, minlength=P)
    with np.errstate(invalid="ignore", divide="ignore"):
        A_s = np.bincount(p, m[q] * A[q] / rho[q] * W, minlength=P) / vol
    grad_rA = np.stack([np.bincount(p, m[q] * A[q] * g[:, d], minlength=P) for d in range(dim)], 1)
    grad_r = np.stack([np.bincount(p, m[q] * g[:, d], minlength=P) for d in range(dim)], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (grad_rA - A_s[:, None] * grad_r) / np.where(rho_s > 0, rho_s, np.nan)[:, None]
